"""sindy.Model: right-hand side, simulation against closed forms, model files shared with the
command-line tool, comparison with data."""

import json
import math
import pickle

import numpy as np
import pytest

import sindy
from conftest import LORENZ_DT, lorenz_truth, run, write_csv


def test_simulate_matches_the_closed_form_of_a_linear_decay():
    # x' = -2 x, x(0) = 1: x(t) = exp(-2 t). The integrator controls the local error per step
    # (rtol, atol); the global error of this stable scalar ODE stays within a few times rtol of
    # |x| <= 1, so the bounds are 25x and 100x rtol. Measured: the default (ERK for this non-stiff
    # model) 6.9e-10 at rtol 1e-8, atol 1e-10 and 2.8e-14 at 1e-12, 1e-14; CVODE BDF 4.2e-8 and
    # 9.7e-12.
    model = sindy.Model(terms=["x"], coefficients=[[-2.0]], state_names=["x"])
    t = np.linspace(0.0, 3.0, 61)
    for method in ("auto", "bdf"):
        x = model.simulate([1.0], t, method=method)
        assert x.shape == (61, 1)
        np.testing.assert_allclose(x[:, 0], np.exp(-2.0 * t), rtol=0, atol=25 * 1e-8)
        tight = model.simulate([1.0], t, rtol=1e-12, atol=1e-14, method=method)
        np.testing.assert_allclose(tight[:, 0], np.exp(-2.0 * t), rtol=0, atol=100 * 1e-12)


def test_simulate_reports_the_integrator_it_chose():
    # Not stiff (one eigenvalue, -2 1/s, at 0.05 s samples): the explicit method, and why.
    decay = sindy.Model(terms=["x"], coefficients=[[-2.0]], state_names=["x"])
    t = np.linspace(0.0, 3.0, 61)
    x, info = decay.simulate([1.0], t, info=True)
    assert info["method"] == "erk"
    assert info["method_reason"].startswith("auto: not stiff at t = 0")
    assert info["steps"] > 0 and info["rhs_evaluations"] > 0
    np.testing.assert_array_equal(x, decay.simulate([1.0], t))
    _, requested = decay.simulate([1.0], t, method="adams", info=True)
    assert (requested["method"], requested["method_reason"]) == ("adams", "requested")
    # Stiff (eigenvalues -1 and -1e5 1/s at 0.01 s samples): CVODE's BDF.
    stiff = sindy.Model(terms=["a", "b"], coefficients=[[-1.0, 0.0], [1e5, -1e5]],
                        state_names=["a", "b"])
    _, info = stiff.simulate([1.0, 0.0], np.linspace(0.0, 1.0, 101), info=True)
    assert info["method"] == "bdf"
    assert info["method_reason"].startswith("auto: stiff at t = 0: stiffness index 303 > 10")
    with pytest.raises(ValueError, match="method 'rk45': expected auto, erk, bdf or adams"):
        decay.simulate([1.0], t, method="rk45")


def test_simulate_holds_the_control_over_each_interval():
    # x' = -x + u with u = 1 on [0, 1) and 0 after (zero-order hold of the rows):
    # x(t) = 1 - exp(-t) up to t = 1, then x(1) exp(-(t - 1)).
    model = sindy.Model(terms=["x", "u"], coefficients=[[-1.0, 1.0]], state_names=["x"],
                        control_names=["u"])
    t = np.linspace(0.0, 2.0, 21)
    u = (t < 1.0 - 1e-12).astype(float).reshape(-1, 1)
    x = model.simulate([0.0], t, u)[:, 0]
    x1 = 1.0 - math.exp(-1.0)
    closed = np.where(t <= 1.0, 1.0 - np.exp(-t), x1 * np.exp(-(t - 1.0)))
    np.testing.assert_allclose(x, closed, rtol=1e-7, atol=1e-9)
    # The same input as a function of time.
    step = model.simulate([0.0], t, lambda s: [1.0 if s < 1.0 - 1e-12 else 0.0])
    np.testing.assert_array_equal(step, x.reshape(-1, 1))


def test_discrete_simulation_iterates_the_map_exactly():
    # x[k+1] = 0.5 x[k] + u[k]: with u = 0, x[k] = 0.5^k exactly in binary floating point.
    model = sindy.Model(terms=["x", "u"], coefficients=[[0.5, 1.0]], state_names=["x"],
                        control_names=["u"], discrete=True, dt=0.1)
    x = model.simulate([1.0], 11, np.zeros((10, 1)))
    assert np.array_equal(x[:, 0], 0.5 ** np.arange(11))
    with pytest.raises(ValueError, match="steps 0.1 s"):
        model.simulate([1.0], np.arange(5) * 0.2, np.zeros((4, 1)))


def test_a_finite_time_singularity_is_a_simulation_error_with_the_solver_message():
    # x' = x^2, x(0) = 1: x(t) = 1 / (1 - t) blows up at t = 1.
    model = sindy.Model(terms=["x^2"], coefficients=[[1.0]], state_names=["x"])
    t = np.linspace(0.0, 2.0, 41)
    with pytest.raises(RuntimeError) as caught:
        model.simulate([1.0], t)
    error = caught.value
    assert isinstance(error, sindy.SimulationError)
    assert "CV_" in str(error) and error.status in ("solver failure", "non-finite")
    assert 0.9 < error.time_reached <= 1.0 + 1e-6
    # Before the failure the samples are the solution; its relative condition grows like
    # 1/(1 - t), so the bound is 1e-5 up to t = 0.5 and 1e-4 up to 0.9 (rtol 1e-8).
    for end, bound in ((0.5, 1e-5), (0.9, 1e-4)):
        good = error.t <= end
        np.testing.assert_allclose(error.x[good, 0], 1.0 / (1.0 - error.t[good]), rtol=bound)


def test_predict_is_the_lorenz_right_hand_side(lorenz):
    _, x = lorenz
    f = lorenz_truth().predict(x[:100])
    X, Y, Z = x[:100].T
    expected = np.column_stack([10 * (Y - X), X * (28 - Z) - Y, X * Y - 8.0 / 3.0 * Z])
    np.testing.assert_allclose(f, expected, rtol=1e-13, atol=1e-12)
    np.testing.assert_allclose(lorenz_truth().predict(x[5]), expected[5], rtol=1e-13)
    # The Jacobian of the symbolic terms: d(10 (y - x))/dx = -10, d(xy - 8z/3)/dz = -8/3.
    J = lorenz_truth().jacobian(x[5])
    np.testing.assert_allclose(J[0], [-10, 10, 0])
    np.testing.assert_allclose(J[2], [Y[5], X[5], -8.0 / 3.0])


def test_save_load_round_trip_and_the_tool_reads_the_file(tmp_path, lorenz, cli):
    t, x = lorenz
    model = sindy.fit(x, t=LORENZ_DT, derivative="fd4", feature_names=["x", "y", "z"])
    path = tmp_path / "lorenz.json"
    model.save(path)
    loaded = sindy.load(path)
    assert np.array_equal(loaded.coefficients, model.coefficients)  # bit for bit
    assert loaded.terms == model.terms and loaded.equations() == model.equations()
    assert loaded.metadata == model.metadata
    assert sindy.Model.load(str(path)).to_json() == model.to_json()
    assert np.array_equal(pickle.loads(pickle.dumps(model)).coefficients, model.coefficients)

    # `sindy predict` on the same file and points: the same right-hand side.
    write_csv(tmp_path / "points.csv", ["t", "x", "y", "z"], [t[:200], x[:200]])
    result = run(cli, "predict", path, tmp_path / "points.csv", "--json")
    assert result.returncode == 0, result.stderr
    rows = np.array(json.loads(result.stdout)["rows"])
    np.testing.assert_allclose(rows, model.predict(x[:200]), rtol=1e-13, atol=1e-11)

    # `sindy compare --json` and Model.compare on the same data: the same metrics.
    write_csv(tmp_path / "data.csv", ["t", "x", "y", "z"], [t[:1500], x[:1500]])
    result = run(cli, "compare", path, tmp_path / "data.csv", "--json")
    assert result.returncode == 0, result.stderr
    from_tool = json.loads(result.stdout)
    mine = model.compare(x[:1500], t=t[:1500])
    for key in ("model", "data"):
        from_tool.pop(key)
    assert mine == from_tool
    state = mine["states"]["x"]
    assert state["one_step"]["fit_percent"] > 99.99 and state["simulation"]["rmse"] < 1e-3
    assert set(state["k_step"]) == {"1", "10", "50"}
    # The free run's integrator, as the tool reports it: the automatic choice (ERK), or the one
    # asked for.
    assert mine["free_run_method"] == "auto" and mine["free_runs"][0]["method"] == "erk"
    bdf = model.compare(x[:1500], t=t[:1500], method="bdf")
    assert bdf["free_runs"][0]["method"] == "bdf"
    assert bdf["free_runs"][0]["method_reason"] == "requested"


def test_a_model_file_of_the_tool_loads(tmp_path, cli):
    from conftest import SOURCE_DIR
    model = sindy.load(SOURCE_DIR / "docs" / "examples" / "lorenz_true.json")
    assert model.equations() == ["x' = -10 x + 10 y", "y' = 28 x - y - x*z",
                                 "z' = -2.66667 z + x*y"]
    assert model.coefficients[2, 2] == -8.0 / 3.0
    assert "note" in model.metadata["provenance"]
    assert "x' = -10 x + 10 y" in repr(model)


def test_refine_on_new_data_returns_a_model_with_the_same_support(lorenz):
    t, x = lorenz
    model = sindy.fit(x, t=LORENZ_DT, derivative="fd", feature_names=["x", "y", "z"])
    refined = model.refine(x[:2000], t=LORENZ_DT, segment=10)
    assert np.array_equal(refined.coefficients != 0, model.coefficients != 0)
    # Second-order differences bias the fit by ~1e-2 here; the output-error refinement removes it.
    before = np.abs(model.coefficients - refined.coefficients).max()
    assert before > 1e-4
    assert refined.metadata["refine"]["final_cost"] < refined.metadata["refine"]["initial_cost"]
    assert "stlsq_coefficients" in refined.metadata
