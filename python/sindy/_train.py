"""Training (sindy.train, the drivers of ``sindy train``) and the validation protocol
(sindy.validate, ``sindy validate --json``)."""

import json
import os
import tempfile
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from . import _core
from ._model import Model

__all__ = ["TrainResult", "train", "validate"]


@dataclass
class TrainResult:
    """The summary of a training run (the keys of ``sindy train``'s summary.json), its learning
    curve, the learned model (dyna-sindy) and the trained policy (``act``)."""

    env: str
    agent: str
    seed: int
    status: str
    final_return_mean: Optional[float]   # the last evaluation: deterministic policy, real env
    final_return_std: Optional[float]
    real_steps: int                      # every real-env step (SINDy data and the gate's included)
    model_steps: int
    wall_seconds: float
    threshold: Optional[float]           # the return that counts as solved
    real_steps_to_threshold: Optional[int]  # at the first evaluation at or above the threshold
    real_steps_to_stay_solved: Optional[int]  # ... from which every later one stays at or above
    model_episodes: int
    cut_model_episodes: int              # model episodes cut at the edge of the trusted region
    model_forced: bool                   # trained on a model the gate refused (force=True)
    gate: Optional[str]                  # dyna-sindy: "validation", "free-run" or "none"
    gate_real_steps: int                 # of real_steps, those the gate took to check the model
    # Arrays per evaluation: real_steps, model_steps, return_mean, return_std, wall_seconds.
    curve: dict = field(repr=False)
    model: Optional[Model] = field(repr=False)
    gate_report: str = field(repr=False)
    summary: dict = field(repr=False)
    # The run's directory (config.json, checkpoint.bin, learning_curve.csv, summary.json,
    # model.json as `sindy train` writes them); None for a run in a temporary directory.
    directory: Optional[str] = None
    _run: object = field(default=None, repr=False, compare=False)

    def act(self, observation, deterministic=True):
        """The trained policy's action for an observation (an env action: a float32 array for a
        Box space, an int for a Discrete one)."""
        action = self._run.act(np.asarray(observation, dtype=float), bool(deterministic))
        spec = _core.env_spec(self.env)
        if spec["action_type"] == "discrete":
            return int(action[0])
        return action.astype(np.float32)


_OPTIONS = ("eval_interval", "eval_episodes", "learning_starts", "updates_per_step",
            "buffer_size", "hidden", "batch_size", "learning_rate", "gamma", "tau",
            "target_entropy", "return_threshold", "exploration_rollouts", "model_episodes",
            "max_real_episodes", "real_when_solved", "refit", "region_margin", "exploration",
            "warmup_correlation", "policy_noise_correlation", "library", "threshold", "gate",
            "fit", "gate_min_fit", "force", "hyperparameters", "model_rollouts")


def train(env="Pendulum-v1", agent="dyna-sindy", seed=1, *, real_steps=None, model_steps=None,
          progress=None, eval_interval=None, eval_episodes=None, learning_starts=None,
          updates_per_step=None, buffer_size=None, hidden=None, batch_size=None,
          learning_rate=None, gamma=None, tau=None, target_entropy=None, return_threshold=None,
          exploration_rollouts=None, model_episodes=None, max_real_episodes=None,
          real_when_solved=None, refit=None, region_margin=None, exploration=None,
          warmup_correlation=None, policy_noise_correlation=None, library=None, threshold=None,
          gate=None, fit=None, gate_min_fit=None, force=None, hyperparameters=None,
          model_rollouts=None, out=None, resume=None):
    """Trains a policy as ``sindy train --env ENV --agent AGENT --seed S`` does.

    agent "dyna-sindy": ``real_steps`` real steps of exploration (R; default the protocol
    table's, e.g. 20 for Pendulum) are fitted by SINDy, the model passes the gate (``gate``
    "validation", whose fresh test rollouts are real steps too and counted in the result's
    ``real_steps``, "free-run" or "none"; ``force=True`` trains on a refused model), then SAC
    trains for
    ``model_steps`` steps on the learned model. agent "sac": SAC on the real env for
    ``real_steps`` steps (the defaults of both: the env's run length in the protocol table,
    ``sindy train --help``); ``hyperparameters="rl-zoo"`` gives it the
    rl-baselines3-zoo's tuned settings (Pendulum-v1, MountainCarContinuous-v0), which replace the
    network, rate, discount and update options (naming one of them too is an error). agent
    "mbpo": model-based policy optimisation for ``real_steps`` real steps, with
    ``model_rollouts`` start observations per rollout round (default 100,000). Every other option is the ``sindy train`` option of
    the same name (``--lr`` is learning_rate, ``--force`` force); unset options take the per-env
    defaults. Evaluation: the deterministic policy on the real env, ``eval_episodes`` episodes
    every ``eval_interval`` training steps and at the end.

    ``out``: the run's directory, as ``sindy train --out`` writes it (default: a temporary one,
    removed afterwards); ``resume=DIR`` continues an interrupted run from its checkpoint with the
    options in DIR/config.json (give no other option), to the same result as an uninterrupted run.

    ``progress(dict)`` is called after every episode. Ctrl-C stops at the next episode (the
    checkpoint is written) and raises KeyboardInterrupt. Raises RuntimeError when the gate refuses the model. Like ``sindy train``,
    the first call tells glibc's allocator to keep freed memory in the process (sysid/memory.hpp:
    TuneHeapForLargeArrays; 3-4x faster network updates), for the rest of the process.
    """
    values = dict(eval_interval=eval_interval, eval_episodes=eval_episodes,
                  learning_starts=learning_starts, updates_per_step=updates_per_step,
                  buffer_size=buffer_size, hidden=None if hidden is None else list(hidden),
                  batch_size=batch_size, learning_rate=learning_rate, gamma=gamma, tau=tau,
                  target_entropy=target_entropy, return_threshold=return_threshold,
                  exploration_rollouts=exploration_rollouts, model_episodes=model_episodes,
                  max_real_episodes=max_real_episodes, real_when_solved=real_when_solved,
                  refit=refit, region_margin=region_margin, exploration=exploration,
                  warmup_correlation=warmup_correlation,
                  policy_noise_correlation=policy_noise_correlation, library=library,
                  threshold=threshold, gate=gate, fit=fit, gate_min_fit=gate_min_fit,
                  force=force, hyperparameters=hyperparameters, model_rollouts=model_rollouts,
                  real_steps=real_steps, model_steps=model_steps)
    settings = {key: value for key, value in values.items() if value is not None}
    if resume is not None:
        text, run = _core.train(env, agent, int(seed), settings, progress, "", str(resume))
        directory = str(resume)
    elif out is not None:
        text, run = _core.train(env, agent, int(seed), settings, progress, str(out), "")
        directory = str(out)
    else:
        with tempfile.TemporaryDirectory(prefix="sindy-train-") as scratch:
            text, run = _core.train(env, agent, int(seed), settings, progress,
                                    os.path.join(scratch, "run"), "")
        directory = None
    summary = json.loads(text)
    points = summary.pop("curve")
    curve = {key: np.array([p[key] for p in points], dtype=float)
             for key in ("real_steps", "model_steps", "return_mean", "return_std", "wall_seconds")}
    core_model = run.model
    return TrainResult(
        env=summary["env"], agent=summary["agent"], seed=summary["seed"], status=summary["status"],
        final_return_mean=summary["final_return_mean"],
        final_return_std=summary["final_return_std"], real_steps=summary["real_steps"],
        model_steps=summary["model_steps"], wall_seconds=summary["wall_seconds"],
        threshold=summary["threshold"], real_steps_to_threshold=summary["real_steps_to_threshold"],
        real_steps_to_stay_solved=summary["real_steps_to_stay_solved"],
        model_episodes=summary["model_episodes"],
        cut_model_episodes=summary["cut_model_episodes"], model_forced=summary["model_forced"],
        gate=summary["gate"], gate_real_steps=summary["gate_real_steps"],
        curve=curve, model=None if core_model is None else Model._wrap(core_model),
        gate_report=run.gate_report, summary=summary, directory=directory, _run=run)


def validate(env="all", *, seed=0, tolerance=5e-5):
    """The paper's identification protocol and the validation gate per env (``sindy validate
    --json``): {"passed", "seed", "envs": {id: {"passed", "P", "P_nonzero",
    "max_coefficient_error", "coefficients": [{"state", "term", "true", "recovered"}], ...}}}."""
    return json.loads(_core.validate(env, int(seed), float(tolerance)))


def aggregate_sweep(directory):
    """The statistics of ``sindy sweep --aggregate DIR`` over the finished runs under
    ``directory`` (rl::AggregateSweep): per env and agent the real steps to the threshold
    (median, quartiles, how many reached it), final returns and the speedup, as a dict. Reads
    only; a run directory missing a file raises RuntimeError naming it."""
    return json.loads(_core.aggregate_sweep(str(directory)))
