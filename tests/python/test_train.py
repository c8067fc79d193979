"""sindy.train: the drivers of `sindy train`, the same run from Python as from the tool."""

import json
import os
import signal

import numpy as np
import pytest

import sindy
from conftest import PENDULUM_TRUE, run

# A small run: 20 real steps of SINDy data (and the gate's), then 600 model steps of SAC with
# 16x16 networks.
SMALL = dict(model_steps=600, hidden=(16, 16), learning_starts=100, eval_interval=300,
             eval_episodes=2)


def test_dyna_sindy_gives_the_tools_run_and_the_true_model(tmp_path, cli):
    progress = []
    result = sindy.train("Pendulum-v1", "dyna-sindy", seed=1, progress=progress.append, **SMALL)
    assert result.status == "finished"
    # R = 20 (the paper's) and the validation gate's fresh test rollouts: real steps too.
    assert result.gate == "validation" and result.gate_real_steps > 0
    assert (result.real_steps, result.model_steps) == (20 + result.gate_real_steps, 600)
    np.testing.assert_array_equal(result.curve["model_steps"], [0, 300, 600])
    assert result.final_return_mean == result.curve["return_mean"][-1]
    assert progress and progress[-1]["model_steps"] == 600
    # The SINDy model of the 20 real steps is the env's map (docs/ENVS.md).
    model = result.model
    for (state, term), value in PENDULUM_TRUE.items():
        i, j = model.state_names.index(state), model.terms.index(term)
        assert model.coefficients[i, j] == pytest.approx(value, abs=1e-12)
    assert model.num_nonzero == len(PENDULUM_TRUE)
    assert "accepted by the validation gate" in result.gate_report
    # The policy acts on observations of the real env, within the action space.
    env = sindy.make("Pendulum-v1")
    obs, _ = env.reset(seed=0)
    action = result.act(obs)
    assert action.dtype == np.float32 and env.action_space.contains(action)
    # `sindy train` with the same options: the same run (every number but the wall time).
    out = run(cli, "train", "--env", "Pendulum-v1", "--agent", "dyna-sindy", "--seed", 1,
              "--steps", 600, "--hidden", "16,16", "--learning-starts", 100, "--eval-interval",
              300, "--eval-episodes", 2, "--out", tmp_path / "run", "--json")
    assert out.returncode == 0, out.stderr
    tool = json.loads(out.stdout)
    mine = dict(result.summary)
    for summary in (tool, mine):
        summary.pop("wall_seconds")
    assert mine == tool


def test_sac_trains_on_the_real_env():
    result = sindy.train("Pendulum-v1", "sac", seed=0, real_steps=300, hidden=(16, 16),
                         learning_starts=100, eval_interval=300, eval_episodes=1)
    assert (result.real_steps, result.model_steps, result.model) == (300, 0, None)
    with pytest.raises(ValueError, match="model_steps: agent 'sac' counts its budget in real steps"):
        sindy.train("Pendulum-v1", "sac", model_steps=10)


def test_mbpo_and_the_rl_zoo_preset():
    # MBPO: 300 real steps, the ensemble trained and rolled out before step 100 (after the 100
    # random steps) with 200 start observations; two SAC updates per real step.
    result = sindy.train("Pendulum-v1", "mbpo", seed=0, real_steps=300, hidden=(16, 16),
                         learning_starts=100, eval_interval=300, eval_episodes=1,
                         model_rollouts=200, updates_per_step=2)
    summary = result.summary
    assert (result.real_steps, result.model_steps) == (300, 200)
    assert summary["model_trainings"] == 1 and summary["updates"] == (300 - 100 + 1) * 2
    assert summary["model_parameters"] > 800_000  # 7 members of 4 x 200
    # The rl-zoo preset sets the network: naming it next to the preset is an error.
    with pytest.raises(ValueError, match="hidden cannot be given with the rl-zoo hyperparameters"):
        sindy.train("Pendulum-v1", "sac", hyperparameters="rl-zoo", hidden=(8, 8))
    with pytest.raises(ValueError, match="learning_starts cannot be given with the rl-zoo"):
        sindy.train("Pendulum-v1", "sac", hyperparameters="rl-zoo", learning_starts=10)
    zoo = sindy.train("MountainCarContinuous-v0", "sac", seed=0, hyperparameters="rl-zoo",
                      real_steps=128, eval_interval=128, eval_episodes=1)
    assert zoo.summary["hyperparameters"] == "rl-zoo" and zoo.summary["updates"] == 128


def test_a_refused_model_and_an_interrupt(tmp_path):
    # A free-run gate that asks for more than a perfect fit (100%) refuses every model.
    with pytest.raises(RuntimeError, match="the gate refused the SINDy model"):
        sindy.train("Pendulum-v1", "dyna-sindy", seed=1, model_steps=100, gate="free-run",
                    gate_min_fit=100.5)
    # Ctrl-C during training stops the run at the next episode and raises KeyboardInterrupt.
    with pytest.raises(KeyboardInterrupt):
        sindy.train("Pendulum-v1", "dyna-sindy", seed=1, model_steps=5000, hidden=(8, 8),
                    progress=lambda p: os.kill(os.getpid(), signal.SIGINT))
    # A progress callback that raises stops the run with its exception.
    def fail(p):
        raise ZeroDivisionError("stop here")
    with pytest.raises(ZeroDivisionError, match="stop here"):
        sindy.train("Pendulum-v1", "dyna-sindy", seed=1, model_steps=5000, hidden=(8, 8),
                    progress=fail)


def _write_run(directory, seed, returns):
    """A finished sac run of Pendulum-v1 evaluated every 1000 real steps with these returns."""
    directory.mkdir(parents=True)
    (directory / "summary.json").write_text(json.dumps(
        {"env": "Pendulum-v1", "agent": "sac", "seed": seed, "status": "finished",
         "wall_seconds": 3.0}))
    rows = ["real_steps,model_steps,return_mean,return_std,wall_seconds"]
    rows += [f"{1000 * k},0,{r},1,{k}" for k, r in enumerate(returns)]
    (directory / "learning_curve.csv").write_text("\n".join(rows) + "\n")


def test_aggregate_sweep_computes_the_sweeps_statistics(tmp_path, cli):
    """Three runs against Pendulum's threshold -200 (the protocol table): the first evaluation
    at or above it is at 1000, 2000 and never; median and quartiles by hand (linear interpolation,
    numpy's default); and the same statistics as `sindy sweep --aggregate`."""
    _write_run(tmp_path / "a", 1, [-1500, -180, -150])
    _write_run(tmp_path / "b", 2, [-1500, -400, -190])
    _write_run(tmp_path / "c", 3, [-1500, -900, -800])
    agg = sindy.aggregate_sweep(tmp_path)
    sac = agg["envs"]["Pendulum-v1"]["agents"]["sac"]
    assert sac["runs"] == 3 and sac["reached"] == 2 and sac["not_reached"] == 1
    steps = sac["real_steps_to_threshold"]
    assert steps["values"] == [1000.0, 2000.0]
    assert steps["median"] == np.median([1000, 2000])
    assert (steps["q1"], steps["q3"]) == tuple(np.percentile([1000, 2000], [25, 75]))
    assert sac["final_return"]["values"] == [-150.0, -190.0, -800.0]
    out = run(cli, "sweep", "--aggregate", tmp_path)
    assert out.returncode == 0, out.stderr
    # The tool's table: mean ± population std of the seeds that reached it, and the count.
    assert "| sac | 3 | 2/3 | - | 1,500 ± 500 |" in out.stdout  # "-": sac has no gate
    with pytest.raises(RuntimeError, match="summary.json"):
        (tmp_path / "d").mkdir()
        (tmp_path / "d" / "learning_curve.csv").write_text("real_steps\n0\n")
        (tmp_path / "d" / "summary.json").write_text("{")
        sindy.aggregate_sweep(tmp_path)


def test_a_run_in_a_directory_resumes_to_the_uninterrupted_result(tmp_path):
    """out= writes the run as `sindy train --out` does; stopped after two episodes (an exception
    in the progress callback stops it at the episode boundary, with a checkpoint), resume= ends
    it with the learning curve and model of the uninterrupted run, bit for bit."""
    whole = sindy.train("Pendulum-v1", "dyna-sindy", seed=3, out=tmp_path / "whole", **SMALL)
    assert whole.directory == str(tmp_path / "whole")
    for name in ("config.json", "checkpoint.bin", "learning_curve.csv", "summary.json",
                 "model.json"):
        assert (tmp_path / "whole" / name).exists(), name
    assert json.loads((tmp_path / "whole" / "summary.json").read_text())["status"] == "finished"
    assert sindy.load(tmp_path / "whole" / "model.json").metadata["provenance"]["env"] == \
        "Pendulum-v1"

    episodes = []

    def stop_after_two(p):
        episodes.append(p)
        if len(episodes) == 2:
            raise RuntimeError("stop here")

    with pytest.raises(RuntimeError, match="stop here"):
        sindy.train("Pendulum-v1", "dyna-sindy", seed=3, out=tmp_path / "split",
                    progress=stop_after_two, **SMALL)
    with pytest.raises(ValueError, match="holds a training run already"):
        sindy.train("Pendulum-v1", "dyna-sindy", seed=3, out=tmp_path / "split", **SMALL)
    with pytest.raises(ValueError, match="give no other option"):
        sindy.train(resume=tmp_path / "split", eval_episodes=3)
    resumed = sindy.train(resume=tmp_path / "split")
    assert resumed.status == "finished"
    for key in ("real_steps", "model_steps", "return_mean", "return_std"):
        np.testing.assert_array_equal(resumed.curve[key], whole.curve[key])
    np.testing.assert_array_equal(resumed.model.coefficients, whole.model.coefficients)
