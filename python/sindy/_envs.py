"""Environments with Gymnasium's API and semantics: sindy.make and sindy.make_model_env.

The dynamics, rewards, terminations and observations are the C++ envs' (docs/ENVS.md: Gymnasium
1.0.0 bit for bit where the arithmetic allows). The reset draws are made here, with numpy's PCG64
generator seeded as Gymnasium seeds it (``reset(seed=s)`` makes
``Generator(PCG64(SeedSequence(s)))``) and the reset distribution of each env's Gymnasium source,
so that ``reset(seed=s)`` starts from the same state as ``gymnasium.make(id).reset(seed=s)``.
"""

from dataclasses import dataclass
from typing import Optional, Tuple

import numpy as np

from . import _core
from ._model import Model, load

__all__ = ["Box", "Discrete", "EnvSpec", "Env", "ModelEnv", "make", "make_model_env", "envs",
           "true_model"]


def _generator(seed):
    """Gymnasium's seeding.np_random: PCG64 from a SeedSequence of the seed (None: OS entropy)."""
    if seed is not None and not (isinstance(seed, (int, np.integer)) and seed >= 0):
        raise ValueError(f"seed {seed!r}: expected a non-negative integer or None")
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(
        None if seed is None else int(seed))))


class _Space:
    _np_random = None

    def seed(self, seed=None):
        """Seeds the generator of sample(); returns [seed]."""
        self._np_random = _generator(seed)
        return [seed]

    @property
    def np_random(self):
        if self._np_random is None:
            self.seed(None)
        return self._np_random


class Box(_Space):
    """A box low <= x <= high of floats (Gymnasium's Box): low, high, shape, dtype."""

    n = None

    def __init__(self, low, high, dtype=np.float32, seed=None):
        self.dtype = np.dtype(dtype)
        self.low = np.asarray(low, dtype=self.dtype)
        self.high = np.asarray(high, dtype=self.dtype)
        self.shape = self.low.shape
        if seed is not None:
            self.seed(seed)

    def sample(self):
        """A uniform draw where both bounds are finite; exponential tails beyond a single bound
        and a standard normal where there is none."""
        rng = self.np_random
        low = self.low.astype(np.float64)
        high = self.high.astype(np.float64)
        below, above = np.isfinite(low), np.isfinite(high)
        out = np.empty(self.shape)
        both, neither = below & above, ~below & ~above
        only_low, only_high = below & ~above, ~below & above
        out[neither] = rng.normal(size=np.count_nonzero(neither))
        out[only_low] = low[only_low] + rng.exponential(size=np.count_nonzero(only_low))
        out[only_high] = high[only_high] - rng.exponential(size=np.count_nonzero(only_high))
        out[both] = rng.uniform(low=low[both], high=high[both], size=np.count_nonzero(both))
        return out.astype(self.dtype)

    def contains(self, x):
        x = np.asarray(x)
        return bool(x.shape == self.shape and np.all(x >= self.low) and np.all(x <= self.high))

    def __repr__(self):
        return f"Box({self.low}, {self.high}, {self.shape}, {self.dtype})"


class Discrete(_Space):
    """The actions 0, 1, ..., n-1 (Gymnasium's Discrete): ``n``, ``start``, ``shape`` ()."""

    shape = ()
    dtype = np.dtype(np.int64)

    def __init__(self, n, start=0, seed=None):
        self.n = int(n)
        self.start = int(start)
        self.low = np.int64(self.start)
        self.high = np.int64(self.start + self.n - 1)
        if seed is not None:
            self.seed(seed)

    def sample(self):
        return np.int64(self.start + self.np_random.integers(self.n))

    def contains(self, x):
        try:
            value = int(x)
        except (TypeError, ValueError):
            return False
        return value == x and self.start <= value < self.start + self.n

    def __repr__(self):
        return f"Discrete({self.n})"


@dataclass(frozen=True)
class EnvSpec:
    """The static description of an env (what ``sindy envs`` prints)."""

    id: str
    alias: str
    dt: float                        # time between steps [s] (MountainCar: 1, time in steps)
    max_episode_steps: int           # the TimeLimit: truncated on the step that reaches it
    reward_threshold: Optional[float]
    state_names: Tuple[str, ...]     # the internal state, in Gymnasium's order
    state_low: Tuple[float, ...]     # the clips and walls of the dynamics (inf: none)
    state_high: Tuple[float, ...]
    control_name: str                # what the dynamics sees (force or torque), its unit, limit
    control_unit: str
    control_limit: float
    observation_names: Tuple[str, ...]
    float32_observation: bool
    effects: Tuple[str, ...]         # the hidden effects this env supports
    effects_act_on: str


def _spec(d):
    return EnvSpec(
        id=d["id"], alias=d["alias"], dt=d["dt"], max_episode_steps=d["max_episode_steps"],
        reward_threshold=d["reward_threshold"], state_names=tuple(d["state_names"]),
        state_low=tuple(d["state_low"]), state_high=tuple(d["state_high"]),
        control_name=d["control_name"], control_unit=d["control_unit"],
        control_limit=d["control_limit"], observation_names=tuple(d["observation_names"]),
        float32_observation=d["float32_observation"], effects=tuple(d["effects"]),
        effects_act_on=d["effects_act_on"])


def _spaces(d):
    if d["action_type"] == "discrete":
        action = Discrete(d["num_actions"])
    else:
        action = Box(d["action_low"], d["action_high"], dtype=np.float32)
    obs_dtype = np.float32 if d["float32_observation"] else np.float64
    observation = Box(d["observation_low"], d["observation_high"], dtype=obs_dtype)
    return action, observation


def _bounds(options, low, high):
    """Gymnasium's maybe_parse_reset_bounds: options {"low", "high"} override the defaults."""
    if options is None:
        return low, high
    low, high = float(options.get("low", low)), float(options.get("high", high))
    if low > high:
        raise ValueError(f"options: low = {low} is above high = {high}")
    return low, high


def _initial_state(env_id, rng, options):
    """The reset draw of Gymnasium 1.0.0's source for each env (docs/ENVS.md, "reset"), or None
    for an env without one here. options={"state": s} starts from exactly s instead."""
    if options is not None and "state" in options:
        return np.asarray(options["state"], dtype=float)
    if env_id == "Pendulum-v1":
        # One uniform(low=-high, high=high) call, high = [x_init, y_init] = [pi, 1].
        x = float(options.get("x_init", np.pi)) if options else np.pi
        y = float(options.get("y_init", 1.0)) if options else 1.0
        high = np.array([x, y])
        return rng.uniform(low=-high, high=high)
    if env_id == "CartPole-v1":
        low, high = _bounds(options, -0.05, 0.05)
        return rng.uniform(low=low, high=high, size=(4,))
    if env_id == "MountainCarContinuous-v0":
        low, high = _bounds(options, -0.6, -0.4)
        return np.array([rng.uniform(low=low, high=high), 0.0])
    if env_id == "InvertedPendulum-v4":
        # qpos, then qvel: init (0) + U(-0.01, 0.01) each; the state is (x, theta, x_dot,
        # theta_dot).
        qpos = 0.0 + rng.uniform(size=2, low=-0.01, high=0.01)
        qvel = 0.0 + rng.uniform(size=2, low=-0.01, high=0.01)
        return np.concatenate([qpos, qvel])
    return None


def _effects(effects):
    """None, a dict {name: magnitude} or a list of "name=value" strings (``--effect``)."""
    if effects is None:
        return {}
    if isinstance(effects, dict):
        return {str(k): float(v) for k, v in effects.items()}
    if isinstance(effects, str):
        effects = [effects]
    return _core.parse_effects(list(effects))


class _GymLike:
    """What the real env and the model env share: spaces, seeding, reset draws, the episode."""

    metadata = {"render_modes": []}
    render_mode = None

    def _setup(self, spec_dict, seed, max_episode_steps):
        self.spec = _spec(spec_dict)
        self.action_space, self.observation_space = _spaces(spec_dict)
        self._float32 = spec_dict["float32_observation"]
        self._np_random = None
        self._pending_seed = seed
        if seed is not None:
            self.action_space.seed(seed)
            self.observation_space.seed(seed)
        self._max_episode_steps = int(max_episode_steps or self.spec.max_episode_steps)
        if self._max_episode_steps < 1:
            raise ValueError(f"max_episode_steps = {max_episode_steps}: must be >= 1")

    @property
    def np_random(self):
        """The generator of the reset draws (seeded by reset(seed=...))."""
        if self._np_random is None:
            self._np_random = _generator(self._pending_seed)
            self._pending_seed = None
        return self._np_random

    @property
    def max_episode_steps(self):
        return self._max_episode_steps

    @property
    def unwrapped(self):
        return self

    def _observation(self, values):
        return np.asarray(values, dtype=np.float32 if self._float32 else np.float64)

    def _action(self, action):
        return np.asarray(action, dtype=np.float64).reshape(-1)

    def _draw(self, seed, options):
        if seed is not None:
            self._np_random = _generator(seed)
            self._pending_seed = None
        return _initial_state(self.spec.id, self.np_random, options)

    def render(self):
        return None

    def close(self):
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


class Env(_GymLike):
    """A real env (sindy.make): reset, step, spaces and spec as in Gymnasium.

    ``step`` after a terminating step raises RuntimeError (reset first); stepping on after
    truncation is allowed, as in Gymnasium. ``state`` is the internal state (float64)."""

    def __init__(self, core, seed=None, max_episode_steps=None):
        self._core = core
        self._setup(core.spec, seed, max_episode_steps)
        core.max_episode_steps = self._max_episode_steps

    def reset(self, *, seed=None, options=None):
        state = self._draw(seed, options)
        if state is None:  # no numpy reset for this env: the library's own generator
            obs = self._core.reset_seeded(int(self.np_random.integers(2**63)))
        else:
            obs = self._core.reset_to_state(state)
        return self._observation(obs), {}

    def step(self, action):
        obs, reward, terminated, truncated, status, message = self._core.step(self._action(action))
        info = {} if status == "ok" else {"status": status, "message": message}
        return self._observation(obs), float(reward), bool(terminated), bool(truncated), info

    @property
    def state(self):
        return self._core.state

    @property
    def effects(self):
        """The hidden effects switched on: {name: magnitude}."""
        return dict(self._core.effects)

    def true_model(self):
        """The exact discrete-time model x_i[k+1] = sum c term as (state, term, c) tuples, with
        this env's effects; empty where the env is not exactly representable."""
        return [tuple(t) for t in self._core.true_model()]

    def control(self, action):
        """The nominal control (force or torque) the dynamics see for ``action``."""
        return self._core.control(self._action(action))

    def __repr__(self):
        return f"<sindy.Env {self.spec.id}>"


class ModelEnv(_GymLike):
    """A learned model stepped as the env ``env_id`` (sindy.make_model_env): the model's step
    (discrete: the map; continuous: one RK4 step of the env's dt with the control held), then the
    env's own state limits, reward, termination and observation, and its TimeLimit.

    A step the model cannot be trusted with ends the episode as a truncation, the state left
    unchanged and the reward 0: it left the trusted region ("left_region"), blew up
    ("non_finite"), or reached a joint limit the env only approximates ("at_limit");
    ``info["model_status"]`` says which."""

    def __init__(self, core, env_id, seed=None, max_episode_steps=None):
        self._core = core
        self._setup(_core.env_spec(env_id), seed, max_episode_steps)
        self._elapsed = 0
        self._terminated = False
        self._started = False

    def reset(self, *, seed=None, options=None):
        state = self._draw(seed, options)
        if state is None:
            raise RuntimeError(f"{self.spec.id}: no reset distribution here; pass "
                               "options={'state': ...}")
        obs = self._core.reset_to_state(state)
        self._elapsed = 0
        self._terminated = False
        self._started = True
        return self._observation(obs), {}

    def step(self, action):
        if not self._started:
            raise RuntimeError(f"{self.spec.id} (learned model): step before reset")
        if self._terminated:
            raise RuntimeError(f"{self.spec.id} (learned model): step after the episode "
                               f"terminated (at step {self._elapsed}); call reset first")
        obs, reward, terminated, status = self._core.step(self._action(action))
        self._elapsed += 1
        truncated = self._elapsed >= self._max_episode_steps
        info = {}
        if status != "ok":
            truncated = True
            info["model_status"] = status
        self._terminated = bool(terminated)
        return self._observation(obs), float(reward), bool(terminated), bool(truncated), info

    @property
    def state(self):
        return self._core.state

    @property
    def region(self):
        """(low, high): the box the model's states must stay in."""
        return self._core.region

    def __repr__(self):
        return f"<sindy.ModelEnv {self.spec.id} (learned model)>"


def envs():
    """The Gymnasium ids of the four envs."""
    return list(_core.env_ids())


def true_model(env_id, effects=None):
    """The exact discrete-time model of ``env_id`` (with hidden ``effects``) as (state, term,
    coefficient) tuples; empty for the envs that are not exactly representable."""
    return [tuple(t) for t in _core.true_model(env_id, _effects(effects))]


def make(env_id, effects=None, seed=None, max_episode_steps=None):
    """A real env by Gymnasium id or alias ("Pendulum-v1", "pendulum"), optionally with hidden
    effects (a dict {"coulomb": 0.3} or ["coulomb=0.3"]). ``seed`` seeds the first reset without
    a seed and the spaces' sample(); ``max_episode_steps`` replaces the TimeLimit."""
    core = _core.make_env(env_id, _effects(effects))
    return Env(core, seed=seed, max_episode_steps=max_episode_steps)


def make_model_env(model, env_id, *, data=None, margin=None, low=None, high=None, seed=None,
                   max_episode_steps=None):
    """The learned ``model`` (a sindy.Model or a model file) stepped as env ``env_id``.

    The model's states must be the env's state variables and its one control the env's control
    (a model fitted on a rollout of the env with feature_names=spec.state_names and
    control_names=[spec.control_name]). Model steps are refused outside a trusted box: with
    ``data`` (the states the model was fitted on, samples x states) the box of the data and of the
    env's resets widened by ``margin`` (default 2) widths per side, as ``sindy train`` does;
    else ``low``/``high`` (default unbounded)."""
    if not isinstance(model, Model):
        model = load(model)
    env_id = _core.resolve_env_id(env_id)
    kwargs = dict(data=None if data is None else np.asarray(data, dtype=float), margin=margin,
                  low=low, high=high)
    kwargs["seed"] = 0 if seed is None else int(seed)
    core = _core.ModelEnv(model._core, env_id, **kwargs)
    return ModelEnv(core, env_id, seed=seed, max_episode_steps=max_episode_steps)


def record(env, steps=0, episodes=1, seed=0, *, policy="random", explore=None, period=None,
           amplitude=None, init_state=None, actions=None, effects=None):
    """Rollouts of ``env`` as ``sindy record`` writes them (envs::Record): a dict with
    ``columns`` (episode, step, t, the internal state, action, reward, terminated, truncated,
    obs_*, and last the nominal control), ``data`` (rows x columns; NaN for the empty cells of
    each episode's final row) and ``episodes`` (steps, return, terminated, truncated per episode).
    ``steps`` 0 means the env's step limit (or the number of ``actions``); ``policy`` is one of
    ``sindy record --policy``'s (random, alternating, sine, balance, correlated, zero...);
    ``actions`` (rows of actions) replace the policy; ``init_state`` starts every episode from
    that internal state. The pairs of consecutive rows of an episode are what a discrete fit
    uses: ``sindy.fit(states, t=dt, u=controls, discrete=True)``."""
    columns, data, summaries = _core.record(
        str(env), int(steps), int(episodes), int(seed), str(policy), explore, period, amplitude,
        None if init_state is None else np.asarray(init_state, dtype=float),
        None if actions is None else np.atleast_2d(np.asarray(actions, dtype=float)),
        _effects(effects))
    return {"columns": list(columns), "data": np.asarray(data), "episodes": list(summaries)}
