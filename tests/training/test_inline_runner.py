"""Short end-to-end runs of the inline runner on a fast Gymnasium env: the run directory contract, the rate
limit, durability (every episode on disk), evaluation rows, eval/plot commands on the result."""

import json

import numpy as np
import pytest

from wildwalk.config import RunConfig
from wildwalk.errors import WildwalkError
from wildwalk.replay import EpisodeStore
from wildwalk.training.checkpoint import CheckpointDir
from wildwalk.training.inline import InlineRunner
from wildwalk.training.metrics import read_metrics


def tiny_config(steps=1200, actors_wait=True, **train):
    config = RunConfig()
    train = {"eval_every_steps": 600, "log_every_s": 0.5, **train}
    config = config.replace("train", env="gym:Pendulum-v1", steps=steps, **train)
    config = config.replace("replay", min_replay_steps=200, actors_wait=actors_wait, compress_episodes=False)
    return config.replace("dmpo", policy_hidden=(16, 16), critic_hidden=(16, 16), num_atoms=11, num_samples=4)


def test_short_run_fills_the_run_directory_contract(tmp_path, capsys):
    run_dir = tmp_path / "run"
    summary = InlineRunner(tiny_config(), run_dir, quiet=True).run()
    assert summary["env_steps"] >= 1200 and not summary["interrupted"]
    # actors_wait: the ratio is exact — the learner took exactly ¼ of the env steps
    assert summary["sgd_steps"] == summary["env_steps"] // 4

    assert RunConfig.load(run_dir / "config.json") == tiny_config()
    rows = read_metrics(run_dir / "metrics.jsonl")
    train = [r for r in rows if r.get("eval") is False]
    evals = [r for r in rows if r.get("eval") is True]
    learner = [r for r in rows if r.get("learner")]
    for r in train:
        assert {"env_steps", "sgd_steps", "episode_return", "episode_length", "actor", "time"} <= set(r)
        assert r["sgd_steps"] <= 0.25 * r["env_steps"]
    assert [r["env_steps"] for r in train] == list(np.cumsum([r["episode_length"] for r in train]))
    assert evals and all(r["episode_length"] == 200 for r in evals)
    # periodic evaluation runs on a robot of its own, never on a training actor's
    assert {r["actor"] for r in evals} == {"eval"} and "eval" not in {r["actor"] for r in train}
    assert learner and "critic_loss" in learner[-1] and learner[-1]["sgd_steps_per_s"] >= 0
    assert list(run_dir.glob("events.out.tfevents.*"))

    stored = list(EpisodeStore(run_dir / "episodes").load_all())
    assert len(stored) == len(train) + len(evals)
    assert {e.info["episode_id"] for e in stored} == {r["episode_id"] for r in train + evals}
    state, _ = CheckpointDir(run_dir / "checkpoints").load_latest()
    assert state["counters"] == {"env_steps": summary["env_steps"], "sgd_steps": summary["sgd_steps"],
                                 "episodes": len(train)}

    # a fresh run may not silently reuse a run directory
    with pytest.raises(WildwalkError, match="--resume"):
        InlineRunner(tiny_config(), run_dir, quiet=True)

    # the eval and plot commands work on the result
    from wildwalk.cli import main

    assert main(["plot", "--run-dir", str(run_dir)]) == 0
    assert (run_dir / "plots" / "return_vs_env_steps.png").stat().st_size > 1000
    assert (run_dir / "plots" / "return_vs_experiment_time.png").exists()

    capsys.readouterr()
    assert main(["eval", "--run-dir", str(run_dir), "--episodes", "2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("per_step_reward_mean", "per_step_reward_std", "episode_length_mean", "episode_length_std",
                "episode_return_mean"):
        assert isinstance(out[key], float)
    assert out["episode_length_mean"] == 200.0 and out["episodes"] == 2
    assert out["sgd_steps"] == summary["sgd_steps"]
    assert len(list((run_dir / "eval_episodes").glob("ep-*.npz"))) == 2

    # resume rebuilds counters from disk + checkpoint, and replay from the newest episodes that fit in memory
    resumed = InlineRunner(tiny_config().replace("replay", capacity_steps=450), run_dir, resume=True, quiet=True)
    assert resumed.limiter.env_steps == summary["env_steps"] and resumed.limiter.sgd_steps == summary["sgd_steps"]
    assert resumed.replay.num_steps == 400  # two 200-step episodes (201 slots each) fit in 450
    assert resumed.replay.sample(64).observation["proprio"].shape == (64, 3)
    resumed.metrics.close()
