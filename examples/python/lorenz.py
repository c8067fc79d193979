#!/usr/bin/env python3
"""The Lorenz system (sigma = 10, rho = 28, beta = 8/3; Lorenz 1963) identified from its own
simulated trajectory with the Python module sindy.

    PYTHONPATH=build/python python3 examples/python/lorenz.py

1. The true model, written as terms and coefficients, is simulated for 10 s from (-8, 8, 27),
   sampled every 0.002 s (5001 samples): the data. (The default integrator: not stiff, so the
   explicit Dormand-Prince 5(4) pair; CVODE BDF for a stiff model.)
2. sindy.fit identifies it back: degree-2 polynomial library (10 terms per equation), dx/dt by
   fourth-order finite differences, STLSQ threshold 0.1.
3. The identified equations, the largest coefficient error against the truth, and the free run
   of the identified model over the first second against the data.
"""

import numpy as np

import sindy

# dx/dt = sigma (y - x), dy/dt = x (rho - z) - y, dz/dt = x y - beta z.
sigma, rho, beta = 10.0, 28.0, 8.0 / 3.0
truth = sindy.Model(terms=["x", "y", "z", "x*y", "x*z"],
                    coefficients=[[-sigma, sigma, 0, 0, 0],
                                  [rho, -1, 0, 0, -1],
                                  [0, 0, -beta, 1, 0]],
                    state_names=["x", "y", "z"])

dt = 0.002                          # sampling interval [s]
t = np.arange(5001) * dt            # 0 .. 10 s
x = truth.simulate([-8.0, 8.0, 27.0], t, rtol=1e-12, atol=1e-12)

model = sindy.fit(x, t=dt, library="poly:2", derivative="fd4", threshold=0.1,
                  feature_names=["x", "y", "z"])
print(f"identified from {len(t)} samples, {model.num_nonzero} of {model.coefficients.size} "
      "coefficients non-zero:")
model.print(precision=6)

# The truth on the fitted library's terms: states x terms, like model.coefficients.
expected = np.zeros_like(model.coefficients)
for i, _ in enumerate(truth.state_names):
    for j, term in enumerate(truth.terms):
        expected[i, model.terms.index(term)] = truth.coefficients[i, j]
error = np.abs(model.coefficients - expected).max()
print(f"largest coefficient error against the truth: {error:.1e}")

horizon = t <= 1.0                  # the first second of free run (Lyapunov time ~1.1 s)
x_free = model.simulate(x[0], t[horizon])
free_error = np.abs(x_free - x[horizon]).max()
print(f"free run over the first second: largest state error {free_error:.1e}")
