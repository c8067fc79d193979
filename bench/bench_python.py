#!/usr/bin/env python3
"""What the Python module adds to a fit: the same SINDy fit through sindy.fit and through the
C++ library alone, on the Lorenz system.

    cmake --build build --target bench_python
    PYTHONPATH=build/python python3 bench/bench_python.py [--samples N ...] [--rounds R]

Data: the Lorenz system (sigma = 10, rho = 28, beta = 8/3) simulated by CVODE from (-8, 8, 27),
N samples every 2 ms. Fit: sindy.fit's defaults (continuous, dx/dt by second-order differences,
poly:2 over (x, y, z): 10 terms, STLSQ threshold 0.1, ridge 0.05).

- Python: sindy.fit(x, t=dt, library="poly:2") as a user calls it, wall time per call: argument
  checks, the copy of the numpy array into the library's matrix, the fit, the model's metadata
  (the provenance and metrics a model file records) and the Python Model object.
- C++: sindy._core._fit_loop_seconds runs the library's part of the same fit (trajectory from an
  Eigen matrix, library from the spec, sysid::FitModel) in a C++ loop with no Python between the
  repetitions, wall time per fit.

The difference is the overhead of the Python module, in microseconds per call. Timings are the
median of `--rounds` rounds (each the mean of enough calls to last ~0.2 s); one thread.
"""

import argparse
import statistics
import time

import numpy as np

import sindy


def lorenz(samples, dt):
    truth = sindy.Model(terms=["x", "y", "z", "x*y", "x*z"],
                        coefficients=[[-10, 10, 0, 0, 0], [28, -1, 0, 0, -1],
                                      [0, 0, -8.0 / 3.0, 1, 0]],
                        state_names=["x", "y", "z"])
    t = np.arange(samples) * dt
    return truth.simulate([-8.0, 8.0, 27.0], t, rtol=1e-10, atol=1e-10)


def per_call(function, seconds=0.2):
    """Mean wall time of one call [s], over enough calls to take about `seconds`."""
    calls, start = 0, time.perf_counter()
    while True:
        function()
        calls += 1
        elapsed = time.perf_counter() - start
        if elapsed >= seconds:
            return elapsed / calls


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--samples", type=int, nargs="+", default=[1000, 10000, 100000])
    parser.add_argument("--rounds", type=int, default=7)
    args = parser.parse_args()
    dt = 0.002
    print(f"sindy {sindy.__version__}: Lorenz, poly:2 (10 terms), STLSQ; median of {args.rounds} "
          "rounds")
    print(f"{'samples':>8} {'python [us]':>12} {'C++ [us]':>10} {'overhead [us]':>14} "
          f"{'overhead [%]':>13}")
    for n in args.samples:
        x = lorenz(n, dt)
        model = sindy.fit(x, t=dt, library="poly:2", feature_names=["x", "y", "z"])
        assert model.num_nonzero == 7, model  # the fit found the Lorenz equations
        python, cpp = [], []
        for _ in range(args.rounds):
            python.append(per_call(lambda: sindy.fit(x, t=dt, library="poly:2")))
            repeats = max(1, int(0.2 / max(python[-1], 1e-6)))
            cpp.append(sindy._core._fit_loop_seconds(x, dt, "poly:2", repeats))
        p, c = statistics.median(python) * 1e6, statistics.median(cpp) * 1e6
        print(f"{n:>8} {p:>12.1f} {c:>10.1f} {p - c:>14.1f} {100 * (p - c) / c:>13.1f}")


if __name__ == "__main__":
    main()
