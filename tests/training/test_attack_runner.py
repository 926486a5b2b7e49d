"""What a file, a flag or a sender can do to the one-machine runner: each is refused with a one-line message naming
the field, before anything is written or lost."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from wildwalk.config import RunConfig
from wildwalk.distributed.validation import EpisodeRejected
from wildwalk.errors import ConfigError, WildwalkError
from wildwalk.training.checkpoint import CheckpointDir, NoCheckpointWarning
from wildwalk.training.inline import InlineRunner
from wildwalk.training.metrics import read_metrics
from wildwalk.types import Episode


def tiny_config(**train) -> RunConfig:
    config = RunConfig().replace("train", env="gym:Pendulum-v1", steps=100_000, eval_every_steps=0, **train)
    config = config.replace("replay", min_replay_steps=50, compress_episodes=False)
    return config.replace("dmpo", policy_hidden=(16, 16), critic_hidden=(16, 16), num_atoms=11, num_samples=4)


def pendulum_episode(steps: int = 20, seed: int = 0, **info) -> Episode:
    rng = np.random.default_rng(seed)
    return Episode(observations={"proprio": rng.uniform(-1, 1, (steps + 1, 3)).astype(np.float32)},
                   actions=rng.uniform(-1, 1, (steps, 1)).astype(np.float32),
                   rewards=rng.uniform(-1, 0, steps).astype(np.float32), discounts=np.ones(steps, np.float32),
                   info={"episode_id": f"ep-{seed}", "actor": "robot", **info})


def _runner(run_dir, config=None, resume=False) -> InlineRunner:
    return InlineRunner(config or tiny_config(), run_dir, resume=resume, quiet=True, local_actors=0)


def _one_line(exc: pytest.ExceptionInfo) -> str:
    message = str(exc.value)
    assert "\n" not in message
    return message


def test_finding4_an_episode_the_runner_cannot_log_is_not_stored(tmp_path):
    """A metrics-row failure used to come after the write: each retry stored another copy."""
    runner = _runner(tmp_path / "run")
    bad = pendulum_episode(final_info={"experiment_time": "soon"})
    for _ in range(3):  # the robot retries
        with pytest.raises(EpisodeRejected) as exc:
            runner.insert_episode(bad)
        assert "info.final_info" in _one_line(exc)
    assert len(runner.store) == 0 and runner.limiter.env_steps == 0
    runner.insert_episode(pendulum_episode(seed=1))
    assert len(runner.store) == 1 and runner.limiter.env_steps == 20


def test_finding4_the_episode_is_written_only_after_its_row_is_built(tmp_path, monkeypatch):
    runner = _runner(tmp_path / "run")
    import wildwalk.training.inline as inline

    def broken_row(episode):
        raise RuntimeError("row")

    monkeypatch.setattr(inline, "episode_row", broken_row)
    with pytest.raises(RuntimeError):
        runner.insert_episode(pendulum_episode())
    assert len(runner.store) == 0


def test_finding9_a_sender_cannot_make_an_evaluation_episode(tmp_path):
    runner = _runner(tmp_path / "run")
    runner.insert_episode(pendulum_episode(eval=True))
    runner.metrics.close()
    [row] = [r for r in read_metrics(runner.paths.metrics) if "episode_id" in r]
    assert row["eval"] is False and runner.limiter.env_steps == 20
    [stored] = runner.store.load_all()
    assert stored.info["claimed_eval"] is True


def test_finding2_the_runner_refuses_episodes_longer_than_its_env(tmp_path):
    runner = _runner(tmp_path / "run")
    with pytest.raises(EpisodeRejected) as exc:
        runner.insert_episode(pendulum_episode(steps=201))  # Pendulum-v1 ends at 200 steps
    assert "episode length 201" in _one_line(exc)
    assert runner.limiter.env_steps == 0 and len(runner.store) == 0


def test_finding5_resume_with_another_agent_leaves_config_json_alone(tmp_path):
    run_dir = tmp_path / "run"
    runner = _runner(run_dir)
    runner.insert_episode(pendulum_episode())
    before = (run_dir / "config.json").read_bytes()
    for changed, field in [(tiny_config().replace("train", agent="blind"), "train.agent"),
                           (tiny_config().replace("dmpo", policy_hidden=(32, 32)), "dmpo.policy_hidden")]:
        with pytest.raises(WildwalkError) as exc:
            _runner(run_dir, changed, resume=True)
        assert field in _one_line(exc)
        assert (run_dir / "config.json").read_bytes() == before  # untouched: the next resume still works
    # a setting that may change on resume (a longer run) is taken and saved
    with pytest.warns(NoCheckpointWarning):
        _runner(run_dir, tiny_config().replace("train", steps=200_000), resume=True)
    assert RunConfig.load(run_dir / "config.json").train.steps == 200_000


def test_finding6_all_checkpoints_corrupt_refuses_to_resume(tmp_path):
    run_dir = tmp_path / "run"
    runner = _runner(run_dir)
    for seed in range(3):
        runner.insert_episode(pendulum_episode(seed=seed))
    (run_dir / "checkpoints" / "ckpt-0000000100.msgpack").write_bytes(b"\x00garbage")
    with pytest.warns(UserWarning), pytest.raises(WildwalkError) as exc:
        _runner(run_dir, resume=True)
    message = _one_line(exc)
    assert "unreadable" in message and "ckpt-0000000100.msgpack" in message


def test_finding6_no_checkpoint_resumes_loudly_and_owes_no_past_steps(tmp_path):
    run_dir = tmp_path / "run"
    runner = _runner(run_dir)
    for seed in range(10):
        runner.insert_episode(pendulum_episode(seed=seed))  # 200 env steps, killed before any checkpoint
    assert not CheckpointDir(run_dir / "checkpoints").paths()
    with pytest.warns(NoCheckpointWarning, match="no checkpoint"):
        resumed = _runner(run_dir, resume=True)
    assert resumed.limiter.env_steps == 200
    assert resumed.limiter.sgd_steps == resumed.limiter.allowed_sgd_steps()  # nothing owed on a frozen replay


@pytest.mark.parametrize("value", [math.inf, math.nan, 0, -1])
def test_finding6_checkpoint_interval_must_be_finite_and_positive(value):
    with pytest.raises(ConfigError) as exc:
        tiny_config().replace("train", checkpoint_interval_s=value)
    assert "checkpoint_interval_s" in _one_line(exc)


def test_finding9_binary_config_json_names_the_file(tmp_path):
    path = tmp_path / "config.json"
    path.write_bytes(b"\x89PNG\r\n\x1a\n\xff\xfe" + bytes(range(256)))
    with pytest.raises(ConfigError) as exc:
        RunConfig.load(path)
    assert str(path) in _one_line(exc) and "binary" in str(exc.value)


def test_finding9_unwritable_run_dir_is_a_clear_error(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    with pytest.raises(WildwalkError) as exc:
        _runner(blocker / "run")  # mkdir fails (as in a read-only file system) before anything else
    assert "run directory" in _one_line(exc)


def test_finding9_disk_full_is_one_clear_error_and_leaves_no_temp_files(tmp_path, monkeypatch):
    import errno
    import os

    import wildwalk.replay.durable as durable

    runner = _runner(tmp_path / "run")

    def full(fd):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(durable.os, "fsync", full)
    with pytest.raises(WildwalkError) as exc:
        runner.insert_episode(pendulum_episode())
    assert "disk full" in _one_line(exc) and "episodes" in str(exc.value)
    with pytest.raises(WildwalkError):
        runner.checkpoint()
    monkeypatch.undo()
    leftovers = [p for p in (tmp_path / "run").rglob(".tmp-*")]
    assert not leftovers and len(runner.store) == 0 and runner.limiter.env_steps == 0


def test_finding9_progress_never_shows_a_negative_eta(capsys):
    from wildwalk.training.progress import TrainingProgress, _fmt_duration

    assert _fmt_duration(-7200.0) == "?"
    progress = TrainingProgress(1000, quiet=True, log_every_s=0.0)
    progress.update(900, 10)
    progress._rate.clear()
    progress._rate.extend([(0.0, 900), (1.0, 1100)])  # past the target, still moving
    progress.update(1100, 20)
    err = capsys.readouterr().err
    assert "-" not in err.split("ETA")[-1] and "learner catching up" in err
