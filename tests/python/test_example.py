"""examples/python/lorenz.py runs and prints what the README quotes; the README's claims about
the module hold (model files the tool simulates, the GIL released in long calls)."""

import os
import re
import subprocess
import sys
import threading
import time

import numpy as np

import sindy
from conftest import LORENZ_DT, SOURCE_DIR, run


def readme_block_after(text, anchor):
    """The first ``` block after the paragraph that contains `anchor`."""
    start = text.index(anchor)
    match = re.search(r"```\n(.*?)```", text[start:], re.S)
    return match.group(1)


def test_the_lorenz_example_prints_what_the_readme_quotes():
    script = SOURCE_DIR / "examples" / "python" / "lorenz.py"
    result = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                            env=dict(os.environ))
    assert result.returncode == 0, result.stderr
    readme = (SOURCE_DIR / "README.md").read_text()
    quoted = readme_block_after(readme, "`examples/python/lorenz.py` simulates the Lorenz system")
    assert result.stdout == quoted
    # And what it prints is the truth: the Lorenz equations, to the printed digits.
    lorenz = "x' = -10 x + 10 y\ny' = 28 x - 0.999999 y - x*z\nz' = -2.66667 z + x*y\n"
    assert lorenz in result.stdout


def test_the_tool_simulates_a_model_saved_from_python(tmp_path, lorenz, cli):
    t, x = lorenz
    model = sindy.fit(x, t=LORENZ_DT, derivative="fd4", feature_names=["x", "y", "z"])
    model.save(tmp_path / "m.json")
    out = tmp_path / "sim.csv"
    result = run(cli, "simulate", tmp_path / "m.json", "--x0", "-8,8,27", "--t-end", 1,
                 "--dt", LORENZ_DT, "-o", out)
    assert result.returncode == 0, result.stderr
    data = np.genfromtxt(out, delimiter=",", names=True)
    mine = model.simulate([-8.0, 8.0, 27.0], data["t"])
    # The same integrator and settings (auto, rtol 1e-8, atol 1e-10) on the same model: the same
    # trajectory.
    np.testing.assert_allclose(np.column_stack([data["x"], data["y"], data["z"]]), mine,
                               rtol=0, atol=1e-9)


def test_long_calls_release_the_gil():
    # sindy.validate("all") is one C++ call of about 1.5 s. Were the GIL held through it, this
    # thread would stand still for all of it; released, it keeps running, so the longest pause
    # between two of its loop iterations stays far below the call's duration.
    worker = threading.Thread(target=lambda: sindy.validate("all"))
    start = time.perf_counter()
    worker.start()
    last, longest = time.perf_counter(), 0.0
    while worker.is_alive():
        now = time.perf_counter()
        longest = max(longest, now - last)
        last = now
    worker.join()
    duration = time.perf_counter() - start
    assert duration > 0.2  # long enough to tell
    assert longest < 0.5 * duration, (longest, duration)
