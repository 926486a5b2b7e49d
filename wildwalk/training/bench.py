"""End-to-end training speed: env steps/s of a real ``wildwalk train`` run at a preset's update ratio.

The learner's SGD rate (``wildwalk.agents.dmpo.bench``) says what one piece costs; what a researcher plans a run
by is the whole loop — simulation and rendering, the actors' policy calls, replay, the learner at the asked ratio
(in simulation the actors wait for it, so the ratio is exact and the learner's cost shows in env steps/s). So this
runs the real command line in a subprocess, in a temporary run directory, and measures env steps/s from the run's
own metrics after the learner has started and compiled (the first ``warmup_steps`` env steps are not timed).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path


def train_env_steps_per_s(agent: str, config_file: str | None = None, steps: int = 4000, warmup_steps: int = 2000,
                          extra: tuple[str, ...] = ()) -> dict:
    """Env steps/s of ``wildwalk train --agent AGENT [--config FILE]`` between ``warmup_steps`` and ``steps``
    (periodic evaluations off). Also the SGD steps per env step done over that span (the ratio held)."""
    from wildwalk.training.metrics import read_metrics

    with tempfile.TemporaryDirectory(prefix="wildwalk-bench-train-") as tmp:
        run_dir = Path(tmp) / "run"
        cmd = [sys.executable, "-m", "wildwalk.cli", "train", "--agent", agent, "--steps", str(steps),
               "--run-dir", str(run_dir), "--quiet", "--eval-every-steps", "0", "--min-replay-steps", "1000",
               *(["--config", config_file] if config_file else []), *extra]
        proc = subprocess.run(cmd, capture_output=True, text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"})
        if proc.returncode != 0:
            raise RuntimeError(f"{' '.join(cmd)} failed ({proc.returncode}): {proc.stderr[-1500:]}")
        rows = [r for r in read_metrics(run_dir / "metrics.jsonl")
                if "env_steps" in r and "sgd_steps" in r and "time" in r]
    timed = [r for r in rows if r["env_steps"] >= warmup_steps]
    if len(timed) < 2:
        raise RuntimeError(f"too few metrics rows after {warmup_steps} env steps to time ({len(timed)})")
    first, last = timed[0], timed[-1]
    span_s = last["time"] - first["time"]
    env = last["env_steps"] - first["env_steps"]
    return {"agent": agent, "config": config_file, "env_steps_per_s": env / span_s if span_s > 0 else float("nan"),
            "sgd_per_env_step": (last["sgd_steps"] - first["sgd_steps"]) / env if env else float("nan"),
            "timed_env_steps": env, "load_average": os.getloadavg()[0]}


if __name__ == "__main__":
    print(json.dumps(train_env_steps_per_s(*(sys.argv[1:3] or ["vision"]))))
