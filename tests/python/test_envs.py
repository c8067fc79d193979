"""sindy.make and sindy.make_model_env: Gymnasium's API and semantics, Gymnasium's reset draws,
and a learned model that steps like the env it was fitted on."""

import numpy as np
import pytest

import sindy
from conftest import pendulum_rollout, run


def gymnasium_generator(seed):
    # Gymnasium 1.0.0's seeding.np_random(seed): Generator(PCG64(SeedSequence(seed))), which is
    # numpy.random.default_rng(seed).
    return np.random.default_rng(seed)


def test_pendulum_reset_is_gymnasiums_first_observation():
    env = sindy.make("Pendulum-v1")
    obs, info = env.reset(seed=42)
    # Gymnasium's Pendulum reset (docs/ENVS.md): one uniform(low=[-pi, -1], high=[pi, 1]) draw,
    # observed as float32 [cos theta, sin theta, theta_dot].
    theta, theta_dot = gymnasium_generator(42).uniform(low=[-np.pi, -1], high=[np.pi, 1])
    expected = np.array([np.cos(theta), np.sin(theta), theta_dot], dtype=np.float32)
    assert obs.dtype == np.float32 and obs.shape == (3,) and info == {}
    np.testing.assert_array_equal(obs, expected)
    np.testing.assert_array_equal(env.state, [theta, theta_dot])
    # A reset without a seed continues the generator, as Gymnasium's does.
    rng = gymnasium_generator(42)
    rng.uniform(low=[-np.pi, -1], high=[np.pi, 1])
    env.reset()
    np.testing.assert_array_equal(env.state, rng.uniform(low=[-np.pi, -1], high=[np.pi, 1]))
    # make(seed=...) seeds the first reset.
    np.testing.assert_array_equal(sindy.make("pendulum", seed=42).reset()[0], expected)


def test_the_other_resets_are_gymnasiums_draws():
    rng = gymnasium_generator(7)
    cartpole = sindy.make("CartPole-v1")
    obs, _ = cartpole.reset(seed=7)
    expected = rng.uniform(low=-0.05, high=0.05, size=(4,)).astype(np.float32)
    np.testing.assert_array_equal(obs, expected)
    rng = gymnasium_generator(7)
    car = sindy.make("MountainCarContinuous-v0")
    car.reset(seed=7)
    np.testing.assert_array_equal(car.state, [rng.uniform(low=-0.6, high=-0.4), 0.0])
    rng = gymnasium_generator(7)
    ip = sindy.make("InvertedPendulum-v4")
    obs, _ = ip.reset(seed=7)
    qpos = rng.uniform(size=2, low=-0.01, high=0.01)
    qvel = rng.uniform(size=2, low=-0.01, high=0.01)
    assert obs.dtype == np.float64  # InvertedPendulum observes float64
    np.testing.assert_array_equal(obs, np.concatenate([qpos, qvel]))
    # options: Gymnasium's bounds, and an exact state.
    car.reset(seed=1, options={"low": -0.5, "high": -0.5})
    np.testing.assert_array_equal(car.state, [-0.5, 0.0])
    cartpole.reset(options={"state": [0.0, 0.1, 0.02, 0.0]})
    np.testing.assert_array_equal(cartpole.state, [0.0, 0.1, 0.02, 0.0])


def test_spaces_and_spec():
    env = sindy.make("Pendulum-v1")
    assert env.spec.id == "Pendulum-v1" and env.spec.max_episode_steps == 200
    assert env.spec.reward_threshold is None and env.spec.dt == 0.05
    assert env.action_space.shape == (1,) and env.action_space.dtype == np.float32
    np.testing.assert_array_equal(env.action_space.low, [-2.0])
    np.testing.assert_array_equal(env.observation_space.high, np.array([1, 1, 8], np.float32))
    env.action_space.seed(3)
    a = [env.action_space.sample() for _ in range(5)]
    env.action_space.seed(3)
    assert all(np.array_equal(p, env.action_space.sample()) for p in a)
    assert all(env.action_space.contains(p) for p in a)
    cartpole = sindy.make("CartPole-v1")
    assert cartpole.action_space.n == 2 and cartpole.spec.reward_threshold == 475.0
    assert cartpole.action_space.sample() in (0, 1)
    assert not cartpole.action_space.contains(2)
    assert cartpole.observation_space.shape == (4,)


def test_pendulum_steps_follow_gymnasiums_equations():
    env = sindy.make("Pendulum-v1")
    env.reset(seed=0)
    for k in range(10):
        th, thdot = env.state
        a = np.array([1.5 - 0.4 * k], dtype=np.float32)
        u = float(np.clip(a, -2, 2)[0])
        obs, reward, terminated, truncated, info = env.step(a)
        # docs/ENVS.md: semi-implicit Euler, reward on the pre-step state.
        newthdot = np.clip(thdot + (3 * 10 / 2 * np.sin(th) + 3.0 * u) * 0.05, -8, 8)
        newth = th + newthdot * 0.05
        norm = ((th + np.pi) % (2 * np.pi)) - np.pi
        assert reward == pytest.approx(-(norm ** 2 + 0.1 * thdot ** 2 + 0.001 * u ** 2), rel=1e-14)
        np.testing.assert_allclose(env.state, [newth, newthdot], rtol=1e-15, atol=1e-15)
        assert not terminated and not truncated and info == {}


def test_time_limit_truncates_and_termination_ends_the_episode():
    env = sindy.make("Pendulum-v1", max_episode_steps=5)
    env.reset(seed=0)
    flags = [env.step([0.0])[3] for _ in range(6)]
    assert flags == [False] * 4 + [True, True]  # stepping on after truncation is allowed
    cartpole = sindy.make("CartPole-v1")
    cartpole.reset(seed=0)
    for k in range(500):
        _, reward, terminated, truncated, _ = cartpole.step(1)  # always push right: falls
        assert reward == 1.0
        if terminated:
            break
    assert terminated and not truncated and k < 50
    with pytest.raises(RuntimeError, match="call Reset first"):
        cartpole.step(1)


def test_hidden_effects_enter_the_true_model():
    env = sindy.make("pendulum", effects=["coulomb=0.3"])
    assert env.effects == {"coulomb": 0.3}
    terms = {(s, t): c for s, t, c in env.true_model()}
    # Coulomb friction mu enters the velocity equation as -dt 3/(m l^2) mu sign(theta_dot).
    assert terms[("theta_dot", "sign(theta_dot)")] == pytest.approx(-0.05 * 3 * 0.3, abs=1e-15)
    assert sindy.true_model("pendulum", {"coulomb": 0.3}) == env.true_model()
    assert sindy.true_model("cartpole") == []


def test_a_model_fitted_on_the_env_steps_like_the_env():
    env = sindy.make("Pendulum-v1")
    states, torques, _, _ = pendulum_rollout(env, steps=20, seed=1, action_seed=1)
    model = sindy.fit(states, t=0.05, u=torques, discrete=True, library="poly:1",
                      terms=["sin(theta)", "cos(theta)"], threshold=0.0009,
                      feature_names=list(env.spec.state_names),
                      control_names=[env.spec.control_name])
    learned = sindy.make_model_env(model, "Pendulum-v1", data=states)
    assert learned.spec == env.spec
    obs_real, _ = env.reset(seed=5)
    obs_model, _ = learned.reset(seed=5)
    np.testing.assert_array_equal(obs_real, obs_model)  # the same Gymnasium reset draw
    env.action_space.seed(11)
    for k in range(60):
        a = env.action_space.sample()
        o1, r1, d1, t1, _ = env.step(a)
        o2, r2, d2, t2, info = learned.step(a)
        assert info == {} and (d1, t1) == (d2, t2)
        assert abs(env.state[1]) < 8  # away from the speed clip, where the fit is the map
        # The model's coefficients are the map's to ~1e-13 and the pendulum's linearisation grows
        # errors by at most e^(sqrt(15) t) ~ 1e4 over 3 s: 1e-8 bounds the states and rewards;
        # the float32 observations then agree to their rounding (6e-8 relative).
        np.testing.assert_allclose(learned.state, env.state, rtol=0, atol=1e-8)
        assert r2 == pytest.approx(r1, abs=1e-8)
        np.testing.assert_allclose(o2, o1, rtol=0, atol=1e-6)
    # Its own TimeLimit (200 steps, or max_episode_steps) and its trusted region.
    short = sindy.make_model_env(model, "pendulum", max_episode_steps=3)
    short.reset(seed=0)
    assert [short.step([0.0])[3] for _ in range(3)] == [False, False, True]
    boxed = sindy.make_model_env(model, "pendulum", low=[-10, -0.5], high=[10, 0.5])
    boxed.reset(options={"state": [0.0, 0.4]})
    _, reward, terminated, truncated, info = boxed.step([2.0])  # theta_dot 0.4 + 0.3 > 0.5
    assert (reward, terminated, truncated) == (0.0, False, True)
    assert info == {"model_status": "left_region"}
    np.testing.assert_array_equal(boxed.state, [0.0, 0.4])


def test_a_model_with_other_names_is_refused():
    model = sindy.Model(terms=["a"], coefficients=[[1.0], [1.0]], state_names=["a", "b"],
                        control_names=["u"], discrete=True, dt=0.05)
    with pytest.raises(ValueError, match="are not Pendulum-v1's state variables"):
        sindy.make_model_env(model, "Pendulum-v1")


def test_record_gives_the_tools_rows_which_follow_the_true_map(tmp_path, cli):
    """sindy.record is `sindy record`: the same columns and values (NaN where the tool leaves a
    cell empty); its consecutive rows follow Pendulum-v1's exact map off the speed clip."""
    rec = sindy.record("Pendulum-v1", steps=50, episodes=2, seed=7)
    cols = rec["columns"]
    data = rec["data"]
    assert data.shape == (2 * 51, len(cols)) and len(rec["episodes"]) == 2
    out = run(cli, "record", "--env", "Pendulum-v1", "--steps", 50, "--episodes", 2, "--seed", 7,
              "-o", tmp_path / "rec.csv")
    assert out.returncode == 0, out.stderr
    tool = np.genfromtxt(tmp_path / "rec.csv", delimiter=",", names=True)
    assert list(tool.dtype.names) == cols
    np.testing.assert_array_equal(np.column_stack([tool[c] for c in cols]), data)
    truth = {(s, t): c for s, t, c in sindy.true_model("Pendulum-v1")}
    i = {c: k for k, c in enumerate(cols)}
    checked = 0
    for r in range(len(data) - 1):
        if data[r, i["episode"]] != data[r + 1, i["episode"]] or np.isnan(data[r, i["torque"]]):
            continue
        th, om, u = data[r, i["theta"]], data[r, i["theta_dot"]], data[r, i["torque"]]
        values = {"theta": th, "theta_dot": om, "torque": u, "sin(theta)": np.sin(th)}
        predicted = {state: sum(c * values[t] for (s, t), c in truth.items() if s == state)
                     for state in ("theta", "theta_dot")}
        if abs(predicted["theta_dot"]) >= 8.0:
            continue  # the speed clip, outside the smooth map
        for state, value in predicted.items():
            # Rounding only: the map's few operations in double precision.
            assert data[r + 1, i[state]] == pytest.approx(value, abs=1e-12)
            checked += 1
    assert checked > 150
    with pytest.raises(ValueError, match="--episodes 0"):
        sindy.record("Pendulum-v1", episodes=0)
