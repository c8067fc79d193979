"""Shared data and helpers of the Python tests (run by CTest: python.*; PYTHONPATH points at the
package in the build tree, SINDY_CLI at build/sindy, SINDY_SOURCE_DIR at the source tree)."""

import os
import pathlib
import subprocess

import numpy as np
import pytest

import sindy

SOURCE_DIR = pathlib.Path(os.environ.get("SINDY_SOURCE_DIR",
                                         pathlib.Path(__file__).resolve().parents[2]))

# The Lorenz system (Lorenz 1963): sigma = 10, rho = 28, beta = 8/3.
LORENZ_TERMS = ["x", "y", "z", "x*y", "x*z"]
LORENZ_COEFFICIENTS = np.array([[-10.0, 10.0, 0.0, 0.0, 0.0],
                                [28.0, -1.0, 0.0, 0.0, -1.0],
                                [0.0, 0.0, -8.0 / 3.0, 1.0, 0.0]])
LORENZ_DT = 0.002  # [s]


def lorenz_truth():
    return sindy.Model(terms=LORENZ_TERMS, coefficients=LORENZ_COEFFICIENTS,
                       state_names=["x", "y", "z"])


def on_library(model, terms, coefficients):
    """`coefficients` (states x `terms`) laid out on `model`'s terms (zeros elsewhere)."""
    out = np.zeros_like(model.coefficients)
    for j, term in enumerate(terms):
        out[:, model.terms.index(term)] = np.asarray(coefficients)[:, j]
    return out


@pytest.fixture(scope="session")
def lorenz():
    """(t, x): 10 s of the true Lorenz system from (-8, 8, 27), the default integrator (ERK: not
    stiff) at rtol = atol = 1e-12, sampled every 2 ms (5001 samples), as scripts/demo simulates it."""
    t = np.arange(5001) * LORENZ_DT
    return t, lorenz_truth().simulate([-8.0, 8.0, 27.0], t, rtol=1e-12, atol=1e-12)


def pendulum_rollout(env, steps, seed, action_seed):
    """One rollout of `env` with uniformly random actions (the action space's sample(), seeded):
    the internal states (steps + 1 rows), the nominal torques (the last row repeats the one
    before: a discrete fit pairs x[k], u[k] with x[k+1] only), the actions and the rewards."""
    env.action_space.seed(action_seed)
    env.reset(seed=seed)
    states, torques, actions, rewards = [env.state], [], [], []
    for _ in range(steps):
        action = env.action_space.sample()
        torques.append(env.control(action))
        _, reward, _, _, _ = env.step(action)
        actions.append(action)
        rewards.append(reward)
        states.append(env.state)
    torques.append(torques[-1])
    return np.array(states), np.array(torques).reshape(-1, 1), actions, np.array(rewards)


# Pendulum-v1's map (docs/ENVS.md; g = 10, m = l = 1, dt = 0.05, away from the speed clip):
# theta_dot' = theta_dot + dt (3g/(2l) sin theta + 3/(m l^2) u),  theta' = theta + dt theta_dot'.
PENDULUM_DT, PENDULUM_G = 0.05, 10.0
PENDULUM_TRUE = {
    ("theta", "theta"): 1.0,
    ("theta", "theta_dot"): PENDULUM_DT,
    ("theta", "sin(theta)"): PENDULUM_DT ** 2 * 1.5 * PENDULUM_G,   # 0.0375
    ("theta", "torque"): PENDULUM_DT ** 2 * 3.0,                     # 0.0075
    ("theta_dot", "theta_dot"): 1.0,
    ("theta_dot", "sin(theta)"): PENDULUM_DT * 1.5 * PENDULUM_G,     # 0.75
    ("theta_dot", "torque"): PENDULUM_DT * 3.0,                      # 0.15
}


@pytest.fixture(scope="session")
def cli():
    """The command-line tool of the same build (build/sindy)."""
    path = os.environ.get("SINDY_CLI")
    if not path or not os.path.exists(path):
        pytest.skip("SINDY_CLI is not set to the sindy tool of this build")
    return path


def run(cli, *args, cwd=None):
    return subprocess.run([cli, *map(str, args)], capture_output=True, text=True, cwd=cwd)


def write_csv(path, names, columns):
    """A CSV the tool reads, every double written with 17 significant digits (exact)."""
    data = np.column_stack(columns)
    np.savetxt(path, data, delimiter=",", header=",".join(names), comments="", fmt="%.17g")
