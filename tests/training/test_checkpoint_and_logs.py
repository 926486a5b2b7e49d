"""Checkpoints (atomic, newest readable wins, damaged newest skipped with a named warning), metrics.jsonl rows,
and the plain progress log of ``--quiet``."""

import json

import numpy as np
import pytest

from wildwalk.config import RunConfig
from wildwalk.errors import ConfigError
from wildwalk.training.checkpoint import (CheckpointDir, CorruptCheckpointWarning, checkpoint_env_steps,
                                         first_past_each_multiple)
from wildwalk.training.inline import InlineRunner
from wildwalk.training.metrics import MetricsLogger, read_metrics
from wildwalk.training.progress import TrainingProgress


def state(step):
    return {"learner": {"params": {"w": np.full((3, 2), step, np.float32)}, "sgd_steps": step},
            "counters": {"env_steps": 4 * step, "sgd_steps": step}}


def test_checkpoints_keep_newest_and_fall_back_past_a_damaged_one(tmp_path):
    ckpts = CheckpointDir(tmp_path, keep=2)
    for step in (10, 20, 30):
        ckpts.save(state(step), step)
    assert [p.name for p in ckpts.paths()] == ["ckpt-0000000020.msgpack", "ckpt-0000000030.msgpack"]
    loaded, path = ckpts.load_latest()
    assert loaded["counters"]["sgd_steps"] == 30
    np.testing.assert_array_equal(loaded["learner"]["params"]["w"], np.full((3, 2), 30, np.float32))
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 3])  # e.g. a disk that lied about fsync
    with pytest.warns(CorruptCheckpointWarning, match=path.name):
        loaded, older = ckpts.load_latest()
    assert loaded["counters"]["sgd_steps"] == 20 and older.name == "ckpt-0000000020.msgpack"
    assert not list(tmp_path.glob(".tmp-*"))


def test_keep_zero_keeps_every_checkpoint_and_the_runner_passes_it_on(tmp_path):
    ckpts = CheckpointDir(tmp_path / "all", keep=0)
    for step in (10, 20, 30, 40):
        ckpts.save(state(step), step)
    assert [int(p.name[5:15]) for p in ckpts.paths()] == [10, 20, 30, 40]
    assert RunConfig().train.keep_checkpoints == 3
    assert RunConfig().replace("train", keep_checkpoints=0).train.keep_checkpoints == 0
    with pytest.raises(ConfigError, match="keep_checkpoints"):
        RunConfig().replace("train", keep_checkpoints=-1)
    config = RunConfig().replace("train", env="gym:Pendulum-v1", keep_checkpoints=0, eval_every_steps=0)
    config = config.replace("dmpo", policy_hidden=(8,), critic_hidden=(8,), num_atoms=5, num_samples=2)
    assert InlineRunner(config, tmp_path / "run", quiet=True).checkpoints.keep == 0


def test_metrics_rows_are_valid_json_with_nonfinite_as_null(tmp_path):
    logger = MetricsLogger(tmp_path)
    logger.write({"env_steps": np.int64(5), "episode_return": np.float32(1.5), "loss": float("nan"), "eval": False},
                 tb_prefix="train", tb_step=5)
    logger.close()
    (tmp_path / "metrics.jsonl").open("a").write('{"cut short by a ki')  # a kill mid-line
    rows = read_metrics(tmp_path / "metrics.jsonl")
    assert rows == [{"env_steps": 5, "episode_return": 1.5, "loss": None, "eval": False}]
    for line in (tmp_path / "metrics.jsonl").read_text().splitlines()[:1]:
        json.loads(line)
    assert list(tmp_path.glob("events.out.tfevents.*"))


def test_quiet_progress_prints_plain_lines(capsys):
    progress = TrainingProgress(total_steps=1000, quiet=True, log_every_s=0.0)
    progress.episode(12.5)
    progress.update(100, 25)
    progress.close()
    err = capsys.readouterr().err
    assert "env steps 100/1,000" in err and "sgd steps 25" in err and "recent return 12.5" in err and "ETA" in err


def test_checkpoints_by_env_steps_fall_at_every_multiple_whatever_the_clock(tmp_path):
    """``checkpoint_every_steps``: one checkpoint per multiple of env steps passed (the time-based interval set far
    beyond the run), so which checkpoints exist does not depend on the machine's speed; refused below 0."""
    with pytest.raises(ConfigError, match="checkpoint_every_steps"):
        RunConfig().replace("train", checkpoint_every_steps=-1)
    config = RunConfig().replace("train", env="gym:Pendulum-v1", keep_checkpoints=0, eval_every_steps=0, steps=1200,
                                 checkpoint_every_steps=300, checkpoint_interval_s=1e6)
    config = config.replace("dmpo", policy_hidden=(8,), critic_hidden=(8,), num_atoms=5, num_samples=2,
                            steps_per_call=1)
    config = config.replace("replay", min_replay_steps=200, sgd_per_env_step=0.25, actors_wait=True)
    runner = InlineRunner(config, tmp_path / "run", quiet=True)
    runner.run()
    env_steps = [runner.checkpoints.load(p)[0]["counters"]["env_steps"] for p in runner.checkpoints.paths()]
    # one as each multiple of 300 env steps is passed (an episode's steps arrive together: within 200 of it),
    # and the exit's
    assert len(env_steps) in (4, 5), env_steps
    for k, multiple in enumerate((300, 600, 900)):
        assert multiple <= env_steps[k] < multiple + 200, env_steps
    assert env_steps[-1] == 1200


def test_evaluation_points_are_the_first_checkpoint_past_each_multiple_of_env_steps(tmp_path):
    ckpts = CheckpointDir(tmp_path, keep=0)
    for sgd in (12, 26, 32, 40, 51, 65):  # env steps = 4 · sgd: 48, 104, 128, 160, 204, 260
        ckpts.save(state(sgd), sgd)
    found = checkpoint_env_steps(tmp_path)
    assert found == [(4 * s, f"ckpt-{s:010d}.msgpack") for s in (12, 26, 32, 40, 51, 65)]
    # by env steps, not by the SGD steps in the name: 104 (sgd 26) and 204 (sgd 51), the later ones skipped
    assert first_past_each_multiple(found, every=100, total=200) == [(104, "ckpt-0000000026.msgpack"),
                                                                      (204, "ckpt-0000000051.msgpack")]
    # a multiple with no checkpoint in its bucket (a run stopped early) is left out, not filled from the next one
    assert first_past_each_multiple([(50, "a"), (230, "x")], every=100, total=300) == [(230, "x")]
    assert first_past_each_multiple([], every=100, total=300) == []
    assert checkpoint_env_steps(tmp_path / "none") == [] and not (tmp_path / "none").exists()
