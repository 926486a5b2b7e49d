"""Kill ``wildwalk train`` with SIGKILL at a random moment, resume it, and check that nothing was lost:
every episode the run logged is on disk, and training continues from the last checkpoint's counters."""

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
SMALL = ["--env", "gym:Pendulum-v1", "--policy-hidden", "16,16", "--critic-hidden", "16,16", "--num-atoms", "11",
         "--num-samples", "4", "--min-replay-steps", "200", "--checkpoint-interval-s", "1", "--log-every-s", "1",
         "--compress-episodes", "false", "--quiet"]


def train(run_dir, *extra):
    env = {**os.environ, "PYTHONPATH": str(ROOT), "JAX_PLATFORMS": "cpu", "XLA_FLAGS": "--xla_force_host_platform_device_count=1"}
    return subprocess.Popen([sys.executable, "-m", "wildwalk.cli", "train", "--run-dir", str(run_dir), *SMALL, *extra],
                            cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def test_sigkill_then_resume_loses_nothing(tmp_path):
    run_dir = tmp_path / "run"
    proc = train(run_dir, "--steps", "1000000")
    deadline = time.time() + 120
    # wait for a checkpoint with SGD steps in it (the file name holds the count)
    while not [p for p in run_dir.glob("checkpoints/ckpt-*.msgpack") if int(p.stem.split("-")[1]) > 0]:
        assert proc.poll() is None, proc.stdout.read()
        assert time.time() < deadline, "no checkpoint within 120 s"
        time.sleep(0.2)
    # let it run on for a random while (mid-episode, mid-write, mid-checkpoint: anything), then kill -9
    time.sleep(random.uniform(1.0, 4.0))
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL

    rows = [r for r in read_metrics(run_dir / "metrics.jsonl") if r.get("eval") is False]
    stored = list(EpisodeStore(run_dir / "episodes").load_all())  # no warning: no file is half-written
    stored_ids = {e.info["episode_id"] for e in stored}
    assert rows and {r["episode_id"] for r in rows} <= stored_ids  # every logged episode is on disk
    disk_steps = sum(len(e) for e in stored)
    state, _ = CheckpointDir(run_dir / "checkpoints").load_latest()
    ckpt_sgd, ckpt_env = int(state["counters"]["sgd_steps"]), int(state["counters"]["env_steps"])
    assert ckpt_sgd > 0 and ckpt_env <= disk_steps

    target = disk_steps + 600
    resumed = train(run_dir, "--resume", "--steps", str(target))
    out, _ = resumed.communicate(timeout=300)
    assert resumed.returncode == 0, out
    assert f"{disk_steps:,} env steps" in out and f"{ckpt_sgd:,} SGD steps from the last checkpoint" in out

    new_rows = [r for r in read_metrics(run_dir / "metrics.jsonl") if r.get("eval") is False][len(rows):]
    assert new_rows, out
    # env steps continue from everything on disk; SGD steps from the checkpoint (never from zero)
    assert new_rows[0]["env_steps"] == disk_steps + new_rows[0]["episode_length"]
    assert new_rows[0]["sgd_steps"] >= ckpt_sgd
    assert new_rows[-1]["env_steps"] >= target
    after = list(EpisodeStore(run_dir / "episodes").load_all())
    assert stored_ids <= {e.info["episode_id"] for e in after}  # nothing collected before the kill was lost
    final, _ = CheckpointDir(run_dir / "checkpoints").load_latest()
    assert final["counters"]["sgd_steps"] >= ckpt_sgd + 0.25 * 600 - 1
    assert final["learner"]["sgd_steps"] >= state["learner"]["sgd_steps"]
