"""sindy.validate (the paper's protocol, the JSON of `sindy validate --json`) and sindy.diagnose
(the missing effect of a model, found on data with a known hidden effect)."""

import json

import numpy as np
import pytest

import sindy
from conftest import PENDULUM_TRUE, run, write_csv


def test_validate_recovers_the_pendulum_map_and_matches_the_tool(cli):
    report = sindy.validate("Pendulum-v1")
    env = report["envs"]["Pendulum-v1"]
    assert report["passed"] and env["passed"]
    assert (env["P"], env["rollout_steps"]) == (36, 20)
    # The recovered coefficients against the env's map (docs/ENVS.md), to the gate's 5e-5 and
    # in fact to rounding.
    rows = {(row["state"], row["term"]): row for row in env["coefficients"]}
    assert set(rows) == set(PENDULUM_TRUE)
    for key, value in PENDULUM_TRUE.items():
        assert rows[key]["true"] == pytest.approx(value, abs=1e-15)
        assert rows[key]["recovered"] == pytest.approx(value, abs=1e-12)
    assert env["max_coefficient_error"] < 5e-5
    result = run(cli, "validate", "--env", "Pendulum-v1", "--json")
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout) == report


def coulomb_pendulum(episodes=8, steps=100, seed=2):
    """Rollouts of Pendulum-v1 with Coulomb friction 0.3 N m and random torques, episodes that
    reach the speed clip left out (the clip is not the effect under test)."""
    env = sindy.make("pendulum", effects={"coulomb": 0.3})
    env.action_space.seed(seed)
    xs, us = [], []
    attempt = 0
    while len(xs) < episodes:
        env.reset(seed=seed + attempt)
        attempt += 1
        states, torques = [env.state], []
        for _ in range(steps):
            a = env.action_space.sample()
            torques.append(env.control(a))
            env.step(a)
            states.append(env.state)
        torques.append(torques[-1])
        states = np.array(states)
        if np.abs(states[:, 1]).max() < 7.99:
            xs.append(states)
            us.append(np.array(torques).reshape(-1, 1))
    return xs, us


def test_diagnose_finds_the_hidden_coulomb_friction():
    xs, us = coulomb_pendulum()
    names = dict(feature_names=["theta", "theta_dot"], control_names=["torque"])
    model = sindy.fit(xs, t=0.05, u=us, discrete=True, library="poly:1", terms=["sin(theta)"],
                      threshold=1e-5, **names)
    report = sindy.diagnose(model, xs, u=us)
    assert report["residual"] == "discrete" and report["significant"]
    best = report["effects"][0]
    assert (best["state"], best["effect"]) == ("theta_dot", "coulomb")
    assert best["term"] == "sign(theta_dot)"
    assert best["significant"] and best["error_after"] < best["error_before"]
    # Coulomb friction mu = 0.3 N m enters theta_dot[k+1] as -dt 3/(m l^2) mu sign(theta_dot)
    # = -0.045. The candidate's coefficient comes from a refit of the equation's terms plus
    # sign(theta_dot) on the same data; the exact map makes it exact to ~1e-10.
    assert best["coefficient"] == pytest.approx(-0.05 * 3.0 * 0.3, abs=1e-6)
    assert report["residuals"]["theta_dot"]["rms"] > 0
    # The refit with the term the diagnosis names recovers the true coefficient too, and then
    # nothing significant is left.
    refit = sindy.fit(xs, t=0.05, u=us, discrete=True, library="poly:1",
                      terms=["sin(theta)", best["term"]], threshold=1e-5, **names)
    i, j = refit.state_names.index("theta_dot"), refit.terms.index("sign(theta_dot)")
    assert refit.coefficients[i, j] == pytest.approx(-0.045, abs=1e-9)
    assert not sindy.diagnose(refit, xs, u=us)["significant"]


def test_diagnose_gives_the_content_of_the_tools_json(tmp_path, cli):
    """sindy.diagnose and `sindy diagnose --json` on the same model file and data: the same
    dict, but for the keys only the tool knows (the file paths and the refit command)."""
    xs, us = coulomb_pendulum(episodes=3)
    names = dict(feature_names=["theta", "theta_dot"], control_names=["torque"])
    model = sindy.fit(xs, t=0.05, u=us, discrete=True, library="poly:1", terms=["sin(theta)"],
                      threshold=1e-5, **names)
    model.save(tmp_path / "model.json")
    columns = [np.concatenate([np.full(len(x), e) for e, x in enumerate(xs)]),
               np.concatenate([0.05 * np.arange(len(x)) for x in xs]),
               np.vstack(xs), np.vstack(us)]
    write_csv(tmp_path / "data.csv", ["episode", "t", "theta", "theta_dot", "torque"], columns)
    out = run(cli, "diagnose", tmp_path / "model.json", tmp_path / "data.csv", "--json")
    assert out.returncode == 0, out.stderr
    tool = json.loads(out.stdout)
    for key in ("model", "data", "fit_command", "refit_output"):
        tool.pop(key)
    mine = sindy.diagnose(sindy.load(tmp_path / "model.json"), xs, t=0.05, u=us)
    assert mine == tool


def test_stick_slip_loop():
    """The stick-slip drive from Python: the linear fit's diagnosis proposes Coulomb friction
    (confirmed by simulation); the refit with sign(v) leaves the stuck rows out and recovers
    v' = 2 F - 2 sign(v) - 4 v to 3% (the test of the C++ loop justifies the bound); exclude and
    roles pass through."""
    t, x, force, exact = sindy.stick_slip_data(seed=1, duration=10.0)
    assert exact.shape == (len(t), 2)
    v = exact[:, 1]
    states = np.column_stack([x, v])
    linear = sindy.fit(states, t, force[:, None], library="poly:1", feature_names=["x", "v"],
                       control_names=["F"], threshold=0.05)
    d = sindy.diagnose(linear, states, t, force[:, None], roles={"x": "position"})
    first = d["effects"][0]
    assert first["state"] == "v" and first["effect"] == "coulomb", first
    assert first["simulation_check"] == "confirmed"
    assert all("cos(x)" != e["term"] for e in d["effects"])
    refit = sindy.fit(states, t, force[:, None], library="poly:1", terms=["sign(v)"],
                      feature_names=["x", "v"], control_names=["F"], threshold=0.05,
                      exclude=["1", "x"])
    xi = dict(zip(refit.terms, refit.coefficients[1, :]))
    assert abs(xi["F"] / 2.0 - 1.0) < 0.03
    assert abs(xi["sign(v)"] / -2.0 - 1.0) < 0.03
    assert abs(xi["v"] / -4.0 - 1.0) < 0.03
    assert "x" not in refit.terms and "1" not in refit.terms
    with pytest.raises(ValueError, match="expected angle, position or rate"):
        sindy.diagnose(linear, states, t, force[:, None], roles={"x": "linear"})
