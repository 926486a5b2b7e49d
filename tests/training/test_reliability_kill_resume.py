"""Fault injection: ``wildwalk train`` SIGKILLed at random moments several times in a row, resumed after each,
then run to its end. Nothing acknowledged is lost, the counters only go forward, and no temp file stays behind."""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

from wildwalk.replay import EpisodeStore
from wildwalk.training.checkpoint import CheckpointDir
from wildwalk.training.metrics import read_metrics

ROOT = Path(__file__).resolve().parents[2]
STEPS = 2400  # 12 Pendulum episodes
SMALL = ["--env", "gym:Pendulum-v1", "--steps", str(STEPS), "--policy-hidden", "16,16", "--critic-hidden", "16,16",
         "--num-atoms", "11", "--num-samples", "4", "--min-replay-steps", "200", "--checkpoint-interval-s", "1",
         "--log-every-s", "1", "--eval-every-steps", "0", "--compress-episodes", "false", "--quiet"]
KILLS = 3


def _train(run_dir: Path, resume: bool) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(ROOT), "JAX_PLATFORMS": "cpu"}
    args = [sys.executable, "-m", "wildwalk.cli", "train", "--run-dir", str(run_dir), *SMALL]
    return subprocess.Popen(args + (["--resume"] if resume else []), cwd=ROOT, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)


def _train_rows(run_dir: Path) -> list[dict]:
    return [r for r in read_metrics(run_dir / "metrics.jsonl") if r.get("eval") is False]


def _temp_files(run_dir: Path) -> list[Path]:
    return [p for p in run_dir.rglob(".tmp-*")] + [p for p in run_dir.rglob("*.tmp")]


def test_repeated_sigkill_and_resume_loses_nothing(tmp_path):
    rng = random.Random()
    run_dir = tmp_path / "run"
    checkpoint_sgd = [0]
    for kill in range(KILLS):
        proc = _train(run_dir, resume=kill > 0)
        # until this segment has logged an episode (so each one trains), then a random moment later
        deadline = time.time() + 60
        seen = len(_train_rows(run_dir)) if (run_dir / "metrics.jsonl").exists() else 0
        while proc.poll() is None and time.time() < deadline:
            if (run_dir / "metrics.jsonl").exists() and len(_train_rows(run_dir)) > seen:
                break
            time.sleep(0.1)
        assert proc.poll() is None, proc.stdout.read()
        time.sleep(rng.uniform(0.0, 1.5))
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)

        # every episode the run logged is on disk; at most the one in flight is on disk and not yet logged
        on_disk = [info["episode_id"] for _, _, info in EpisodeStore(run_dir / "episodes").headers()]
        logged = [r["episode_id"] for r in _train_rows(run_dir)]
        assert len(on_disk) == len(set(on_disk)) and set(logged) <= set(on_disk)
        assert len(set(on_disk) - set(logged)) <= 1 * (kill + 1)
        found = CheckpointDir(run_dir / "checkpoints").load_latest()
        if found is not None:  # checkpoints only go forward
            checkpoint_sgd.append(int(found[0]["counters"]["sgd_steps"]))
            assert checkpoint_sgd[-1] >= max(checkpoint_sgd[:-1])

    proc = _train(run_dir, resume=True)
    out, _ = proc.communicate(timeout=120)
    assert proc.returncode == 0, out

    rows = _train_rows(run_dir)
    stored = list(EpisodeStore(run_dir / "episodes").load_all())  # no warning: no file is half-written
    disk_steps = sum(len(e) for e in stored)
    disk_ids = {e.info["episode_id"] for e in stored}
    assert {r["episode_id"] for r in rows} <= disk_ids and len(disk_ids) == len(stored)
    assert len(disk_ids) - len({r["episode_id"] for r in rows}) <= KILLS  # killed between write and log
    # env steps and episode counts only go forward, across every resume, and end at what is on disk
    env = [r["env_steps"] for r in rows]
    assert env == sorted(env) and len(set(env)) == len(env)
    assert [r["episodes"] for r in rows] == sorted(r["episodes"] for r in rows)
    state, _ = CheckpointDir(run_dir / "checkpoints").load_latest()
    assert int(state["counters"]["env_steps"]) == disk_steps >= STEPS
    assert int(state["counters"]["episodes"]) == len(stored)
    assert int(state["counters"]["sgd_steps"]) >= max(checkpoint_sgd)
    assert not _temp_files(run_dir)
