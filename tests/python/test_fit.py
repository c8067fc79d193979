"""sindy.fit against systems whose equations are known: the Lorenz system (continuous) and the
Pendulum-v1 map (discrete)."""

import numpy as np
import pytest

import sindy
from conftest import (LORENZ_COEFFICIENTS, LORENZ_DT, LORENZ_TERMS, PENDULUM_TRUE, lorenz_truth,
                      on_library, pendulum_rollout)


def test_lorenz_fd4_recovers_the_true_coefficients_and_support(lorenz):
    t, x = lorenz
    model = sindy.fit(x, t=LORENZ_DT, library="poly:2", derivative="fd4", threshold=0.1,
                      feature_names=["x", "y", "z"])
    assert model.terms == ["1", "x", "y", "z", "x^2", "x*y", "x*z", "y^2", "y*z", "z^2"]
    expected = on_library(model, LORENZ_TERMS, LORENZ_COEFFICIENTS)
    # -10, 10, 28, -1, -1, -8/3, 1 and nothing else. Tolerance: fd4's truncation error
    # h^4/30 |x^(5)| at h = 2 ms biases the regression targets; on this trajectory it moves the
    # coefficients by 3.2e-6 (docs/results/noise_robustness.md: 3.1e-6 on the README's Lorenz run),
    # so 1e-4 is a 30x margin and still 1000x below the threshold 0.1 that decides the support.
    np.testing.assert_allclose(model.coefficients, expected, rtol=0, atol=1e-4)
    assert np.array_equal(model.coefficients != 0, expected != 0)
    assert model.num_nonzero == 7
    assert model.equations() == ["x' = -10 x + 10 y", "y' = 28 x - 0.999999 y - x*z",
                                 "z' = -2.66667 z + x*y"]
    assert model.score(x, t=LORENZ_DT) > 0.999999


def test_lorenz_with_exact_derivatives_is_exact_to_rounding(lorenz):
    # Supplied dx/dt (PySINDy's x_dot) bypasses differentiation: the regression is then exact
    # and least squares on a library of condition number ~1e2 recovers the coefficients to
    # ~1e2 x 1e-16 of their size; 1e-10 leaves four orders of margin.
    t, x = lorenz
    x_dot = lorenz_truth().predict(x)
    model = sindy.fit(x, t=t, x_dot=x_dot, library="poly:2", threshold=0.1,
                      feature_names=["x", "y", "z"])
    np.testing.assert_allclose(model.coefficients,
                               on_library(model, LORENZ_TERMS, LORENZ_COEFFICIENTS),
                               rtol=0, atol=1e-10)


def test_two_episodes_give_the_same_model_as_one(lorenz):
    # Episodes never share a stencil: the first and second halves as two episodes fit the same
    # equations (2500 and 2501 samples of the attractor).
    t, x = lorenz
    halves = [x[:2500], x[2500:]]
    model = sindy.fit(halves, t=LORENZ_DT, library="poly:2", derivative="fd4",
                      feature_names=["x", "y", "z"])
    np.testing.assert_allclose(model.coefficients,
                               on_library(model, LORENZ_TERMS, LORENZ_COEFFICIENTS),
                               rtol=0, atol=1e-4)
    assert model.metadata["provenance"]["episodes"] == 2
    assert model.metadata["provenance"]["samples"] == 5001


def test_default_names_and_time_array(lorenz):
    t, x = lorenz
    model = sindy.fit(x, t=t, derivative="fd4")
    assert model.state_names == ["x0", "x1", "x2"]
    assert model.equations()[0] == "x0' = -10 x0 + 10 x1"


def test_ensemble_includes_exactly_the_true_terms(lorenz):
    t, x = lorenz
    model = sindy.fit(x, t=LORENZ_DT, derivative="fd4", feature_names=["x", "y", "z"],
                      ensemble=10, ensemble_seed=3)
    ens = model.ensemble
    truth = on_library(model, LORENZ_TERMS, LORENZ_COEFFICIENTS)
    # Bootstrap samples of noise-free data all keep the true support: inclusion 1 there, 0 off it.
    assert np.array_equal(ens["inclusion"], (truth != 0).astype(float))
    np.testing.assert_allclose(ens["median"], truth, rtol=0, atol=1e-4)
    assert ens["models"] == 10


def test_best_subset_and_refine_keep_the_lorenz_model(lorenz):
    t, x = lorenz
    truth = None
    for options in (dict(method="best-subset", max_terms=3), dict(refine=True, refine_segment=10)):
        model = sindy.fit(x, t=LORENZ_DT, derivative="fd4", feature_names=["x", "y", "z"],
                          **options)
        truth = on_library(model, LORENZ_TERMS, LORENZ_COEFFICIENTS)
        assert np.array_equal(model.coefficients != 0, truth != 0), options
        np.testing.assert_allclose(model.coefficients, truth, rtol=0, atol=1e-4)
    # Refinement minimises the output error on the samples themselves, not on the fd4
    # derivatives, so it removes the differentiation bias: 3.2e-6 -> below 1e-6.
    assert np.abs(model.coefficients - truth).max() < 1e-6
    assert model.metadata["refine"]["final_cost"] <= model.metadata["refine"]["initial_cost"]


def test_pendulum_rollout_gives_the_known_discrete_map():
    # One 20-step rollout of Pendulum-v1 with random torques, as scripts/demo records it, fitted
    # with the demo's library (1, theta, theta_dot, torque, sin, cos) and the paper's threshold.
    env = sindy.make("Pendulum-v1")
    states, torques, _, _ = pendulum_rollout(env, steps=20, seed=1, action_seed=1)
    assert np.abs(states[:, 1]).max() < 8  # away from the speed clip, where the map is exact
    model = sindy.fit(states, t=0.05, u=torques, discrete=True, library="poly:1",
                      terms=["sin(theta)", "cos(theta)"], threshold=0.0009,
                      feature_names=["theta", "theta_dot"], control_names=["torque"])
    assert model.discrete and model.dt == pytest.approx(0.05, rel=1e-12)
    expected = np.zeros_like(model.coefficients)
    for (state, term), value in PENDULUM_TRUE.items():
        expected[model.state_names.index(state), model.terms.index(term)] = value
    # The env's map is linear in these terms and the data carry only double rounding, so the
    # least-squares fit (21 samples, 6 well-separated terms) is exact to ~1e-13; 1e-9 margin.
    np.testing.assert_allclose(model.coefficients, expected, rtol=0, atol=1e-9)
    assert np.array_equal(model.coefficients != 0, expected != 0)
    # The env's own statement of its true model agrees (envs::Task::TrueModel).
    for state, term, value in env.true_model():
        assert PENDULUM_TRUE[(state, term)] == pytest.approx(value, abs=1e-15)
    assert model.equations(4) == [
        "theta[k+1] = theta + 0.05 theta_dot + 0.0075 torque + 0.0375 sin(theta)",
        "theta_dot[k+1] = theta_dot + 0.15 torque + 0.75 sin(theta)"]


def test_best_subset_fits_the_mountaincar_map_from_100_steps_where_stlsq_cannot():
    """100 random-action steps of MountainCarContinuous-v0 cannot separate 1, x^2 and cos(3x)
    (the library is rank-deficient there): STLSQ refuses, best subset recovers the exact map,
    as `sindy fit --method best-subset` does (tests/apps/fit_cli_test.cpp)."""
    env = sindy.make("MountainCarContinuous-v0")
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    states, forces = [np.array(env.state)], []
    for _ in range(100):
        action = rng.uniform(-1.0, 1.0, size=1)
        forces.append([env.control(action)])
        _, _, terminated, _, _ = env.step(action)
        states.append(np.array(env.state))
        if terminated:
            break
    x = np.array(states[:-1])
    u = np.array(forces)
    # The pairs (x[k], u[k]) -> x[k+1]: the last state has no control, so it ends the arrays as
    # the next state of the last pair.
    x_all = np.vstack([x, states[-1]])
    u_all = np.vstack([u, u[-1:]])
    options = dict(t=1.0, u=u_all, discrete=True, library="paper:mountaincar", threshold=0.0009,
                   feature_names=["position", "velocity"], control_names=["force"])
    with pytest.raises(RuntimeError, match="rank-deficient"):
        sindy.fit(x_all, **options)
    with pytest.warns(sindy.FitWarning, match="best-subset selection fitted only full-rank"):
        model = sindy.fit(x_all, method="best-subset", rank_tolerance=1e-4, **options)
    truth = {(s, term): c for s, term, c in env.true_model()}
    for k, state in enumerate(model.state_names):
        for j, term in enumerate(model.terms):
            expected = truth.get((state, term), 0.0)
            # 5e-5, the bound of the command-line test: the data are the exact map (no noise, no
            # clip reached), so the error is rounding amplified by the conditioning of 100
            # samples, far below the smallest true coefficient 0.0015; the support must be exact.
            assert abs(model.coefficients[k, j] - expected) < 5e-5, (state, term)
            assert (model.coefficients[k, j] == 0.0) == (expected == 0.0), (state, term)
    assert model.metadata["provenance"]["method"] == "best-subset"


def test_weak_form_on_noisy_lorenz_and_the_noise_estimate(lorenz):
    # 5% Gaussian noise on each state (seeded). The weak form keeps the support and the
    # coefficients within 5% (sysid weak_test: 4.4% worst at 5% noise on its own draw; the
    # README's 5-draw spread: at most 2.5%); the strong form with the same thresholds is
    # further off in the norm of the coefficients.
    t, x = lorenz
    rng = np.random.default_rng(4)
    noisy = x + 0.05 * x.std(axis=0) * rng.standard_normal(x.shape)
    estimate = sindy.estimate_noise(noisy, LORENZ_DT)
    # The 6th-difference estimate of 5%: its spread on ~5000 samples is ~3%.
    np.testing.assert_allclose(estimate["relative"], 0.05, rtol=0.15)
    assert estimate["step"] == pytest.approx(LORENZ_DT)
    assert estimate["corner_frequency"].shape == (3,)
    weak = sindy.fit(noisy, t=LORENZ_DT, library="poly:2", weak=True, threshold=0.5,
                     threshold_noise=3, feature_names=["x", "y", "z"])
    expected = on_library(weak, LORENZ_TERMS, LORENZ_COEFFICIENTS)
    assert np.array_equal(weak.coefficients != 0, expected != 0)
    nonzero = expected != 0
    assert np.max(np.abs(weak.coefficients[nonzero] / expected[nonzero] - 1)) < 0.05
    strong = sindy.fit(noisy, t=LORENZ_DT, library="poly:2", threshold=0.5,
                       feature_names=["x", "y", "z"])
    assert (np.linalg.norm(weak.coefficients - expected)
            < np.linalg.norm(strong.coefficients - expected))
    with pytest.raises(ValueError, match="weak_hold 'cubic': expected zoh or linear"):
        sindy.fit(noisy, t=LORENZ_DT, weak=True, weak_hold="cubic")
    with pytest.raises(ValueError, match="--weak"):
        sindy.fit(noisy, t=LORENZ_DT, weak=True, discrete=True)
