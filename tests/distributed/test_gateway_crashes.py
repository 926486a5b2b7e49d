"""Crashes, with real processes (``wildwalk serve`` and ``wildwalk actor``) and SIGKILL: a robot killed
mid-episode does not stop the learner; a learner killed mid-run and restarted with ``--resume`` gets every
spooled episode once — none lost, none twice."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from distributed_helpers import finished_ids, stored_ids, tiny_config

from wildwalk.distributed import auth
from wildwalk.training.metrics import read_metrics

pytestmark = pytest.mark.slow


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wildwalk(*args: str, log: Path) -> subprocess.Popen:
    env = {**os.environ, "PYTHONUNBUFFERED": "1", "JAX_PLATFORMS": "cpu"}
    return subprocess.Popen([sys.executable, "-m", "wildwalk.cli", *args], stdout=open(log, "ab"),
                            stderr=subprocess.STDOUT, env=env, cwd=Path(__file__).resolve().parents[2])


def wait_for(predicate, timeout: float, what: str, procs=()):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return
        for p in procs:
            assert p.poll() is None, f"process {p.args} exited with {p.returncode} while waiting for {what}"
        time.sleep(0.25)
    raise AssertionError(f"timed out after {timeout:.0f} s waiting for {what}")


def sgd_steps(run_dir: Path) -> int:
    rows = [r for r in read_metrics(run_dir / "metrics.jsonl") if r.get("learner")]
    return rows[-1]["sgd_steps"] if rows else 0


def test_robot_and_learner_crashes_lose_nothing(tmp_path, tls_dir, tokens):
    run_dir, port = tmp_path / "run", free_port()
    config = tmp_path / "tiny.json"
    tiny_config().save(config)
    serve_args = ["serve", "--run-dir", str(run_dir), "--listen", f"127.0.0.1:{port}", "--tls-dir", str(tls_dir),
                  "--tokens", str(tokens), "--quiet"]

    def robot(name: str, location: str) -> subprocess.Popen:
        return wildwalk("actor", "--server", f"127.0.0.1:{port}", "--token-file", str(tmp_path / f"{name}.token"),
                        "--ca-cert", str(tls_dir / auth.CA_CERT), "--robot", "sim", "--location", location,
                        "--spool", str(tmp_path / f"spool-{name}"), "--heartbeat-s", "0.5",
                        "--max-backoff-s", "1", "--drain-s", "60", log=tmp_path / f"{name}.log")

    procs = []
    try:
        learner = wildwalk(*serve_args, "--config", str(config), log=tmp_path / "serve.log")
        procs.append(learner)
        lab, home = robot("lab-op3", "lab"), robot("home-op3", "home")
        procs += [lab, home]
        episodes = run_dir / "episodes"
        wait_for(lambda: len(finished_ids(tmp_path / "spool-lab-op3")) >= 3, 180, "the lab robot's episodes",
                 procs)

        # 1. kill a robot mid-episode: the learner keeps learning from the other
        lab.send_signal(signal.SIGKILL)
        lab.wait()
        wait_for(lambda: sgd_steps(run_dir) > 0, 120, "the learner's first gradient steps", [learner, home])
        seen, steps = len(list(episodes.glob("ep-*.npz"))), sgd_steps(run_dir)
        wait_for(lambda: len(list(episodes.glob("ep-*.npz"))) > seen + 2 and sgd_steps(run_dir) > steps, 120,
                 "more episodes and gradient steps after the robot died", [learner, home])

        # 2. kill the learner mid-run: the robot keeps acting on its last weights and spools
        learner.send_signal(signal.SIGKILL)
        learner.wait()
        spooled = lambda: len(list((tmp_path / "spool-home-op3" / "pending").glob("ep-*.npz")))  # noqa: E731
        wait_for(lambda: spooled() >= 2, 120, "episodes spooling on the robot while the learner is down", [home])

        # 3. restart the learner with --resume, and the killed robot: spools drain into the learner
        learner = wildwalk(*serve_args, "--resume", log=tmp_path / "serve.log")
        lab = robot("lab-op3", "lab")
        procs += [learner, lab]
        before = len(finished_ids(tmp_path / "spool-lab-op3"))
        wait_for(lambda: sgd_steps(run_dir) > steps, 180, "learning after the resume", [learner, home, lab])
        wait_for(lambda: len(finished_ids(tmp_path / "spool-lab-op3")) > before, 120,
                 "the restarted robot's episodes", [learner, home, lab])
        for p in (lab, home):  # stop the robots: they end the episode in flight and drain their spools
            p.send_signal(signal.SIGTERM)
        for p in (lab, home):
            assert p.wait(timeout=120) == 0
        learner.send_signal(signal.SIGTERM)
        assert learner.wait(timeout=120) == 0
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait()

    reported = finished_ids(tmp_path / "spool-lab-op3") + finished_ids(tmp_path / "spool-home-op3")
    on_disk = stored_ids(run_dir / "episodes")
    assert len(on_disk) == len(set(on_disk)), "an episode was stored twice"
    assert set(on_disk) == set(reported), "learner's episodes differ from the robots' finished episodes"
    assert not list((tmp_path / "spool-home-op3" / "pending").glob("ep-*.npz"))
    assert "resumed" in (tmp_path / "serve.log").read_text()
