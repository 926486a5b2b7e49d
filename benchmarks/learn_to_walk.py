"""How fast wildwalk learns to walk: environment steps until the simulated OP3 stays up, walks, walks briskly.

A long run (hours on a CPU; not part of CI). It trains an agent in the simulated court through ``wildwalk train``
with periodic evaluation episodes (the policy's mean action; ground truth from the simulator), and reports the
environment steps — and the experiment hours they take at 20 Hz, and the run's own ``experiment_time``, which
also counts stand-ups and pauses between episodes — until the agent

* **upright**: stays up for whole episodes (every evaluation episode at that point reaches the step limit unfallen);
* **walk 0.1**: walks forward at >= 0.1 m/s (true speed along the true heading, mean over the evaluation's steps)
  with at most ``--max-falls-per-min`` falls per minute in those episodes (so falling forward does not count);
* **walk 0.25**: the same at >= 0.25 m/s (the aim: within 150k env steps blind, reset-free).

Usage::

    python benchmarks/learn_to_walk.py blind --steps 300000 --run-dir runs/ltw-blind
    python benchmarks/learn_to_walk.py vision --steps 1000000 --run-dir runs/ltw-vision -- --batch-size 64
    python benchmarks/learn_to_walk.py blind --run-dir runs/blind-a --report-only   # analyse a run as it is
    python benchmarks/learn_to_walk.py blind --seeds 3 --steps 150000 --run-dir runs/rf -- --config experiments/X.json

``--seeds N`` trains one run per seed, one after the other (one learning run at a time keeps throughput figures
honest on a small machine), in ``RUN/seed-K``, and writes the milestones of every seed, their median and the worst
seed to ``RUN/learn_to_walk_seeds.json`` with one PNG of every seed's evaluation curve: seeds are part of the result.

Everything after ``--`` goes to ``wildwalk train`` unchanged (any ``--SETTING VALUE``). Resumable: run the same
command again and training continues with ``wildwalk train --resume`` (the run's config.json keeps its settings);
the milestones are recomputed from the run's ``metrics.jsonl`` every time, so nothing is lost by an interruption.
``--report-only`` trains nothing and analyses whatever the run directory holds (also a run started by hand).

Output: ``RUN/learn_to_walk.json`` and ``RUN/learn_to_walk.png`` (or ``--out PREFIX`` → PREFIX.json, PREFIX.png),
rewritten at every poll; with ``--final-eval-episodes N`` (default 10) a closing ``wildwalk eval --json`` over N
nominal-court episodes is added under ``final_eval``. With ``--eval-checkpoints N`` also PREFIX.md: the evaluated
checkpoints as the Markdown table docs/learning.md carries, and (``--seeds``) under ``best_steady`` each seed's
fastest checkpoint at <= 1 fall/min, their median, the worst, and by what factor they miss 0.25 m/s; under
``best_steady_within_budget`` the same among the checkpoints up to ``--budget-steps`` (150k, the reset-free target's
budget), so a run trained past the budget is judged at it too.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from collections import defaultdict
from pathlib import Path

CONTROL_DT = 0.05  # 20 Hz
THRESHOLDS = {"walk_0.1": 0.1, "walk_0.25": 0.25}


# ----------------------------------------------------------------------------------------------------- analysis
def read_rows(run_dir: Path) -> list[dict]:
    from wildwalk.training.metrics import read_metrics  # the one reader: a line being written is skipped

    return read_metrics(run_dir / "metrics.jsonl")


def cumulative_experiment_time(rows: list[dict]) -> list[float | None]:
    """The run's experiment time (s) at each training episode row: the robot time of all its actors so far.

    Each actor (robot) keeps its own experiment clock (``experiment_time`` in its rows, counting get-ups and pauses
    between episodes); its uptime, continued across the restarts of a ``--resume``, is
    :func:`wildwalk.eval.figures.robot_uptime`'s. The run's figure is the sum over actors — what one robot would have
    needed — so that runs with different numbers of actors compare. Evaluation rows (their own held-out robot)
    count no time."""
    import numpy as np

    from wildwalk.eval.figures import robot_uptime

    by_actor: dict[object, list[int]] = defaultdict(list)
    for i, r in enumerate(rows):
        if r.get("experiment_time") is not None and "episode_length" in r and not r.get("eval"):
            by_actor[r.get("actor")].append(i)
    uptime_at: dict[int, float] = {}
    for indices in by_actor.values():
        mine = [rows[i] for i in indices]
        uptime_at.update(zip(indices, robot_uptime(mine, np.zeros(len(mine), bool)).tolist()))
    out: list[float | None] = []
    latest: dict[object, float] = {}
    for i, r in enumerate(rows):
        if i not in uptime_at:
            out.append(None)
            continue
        latest[r.get("actor")] = uptime_at[i]
        out.append(sum(latest.values()))
    return out


def is_fall(episode: dict) -> bool:
    """A fall: the episode was terminated (the robot's own IMU estimate passed 60°) or ended with the true torso past
    60°. The true-pose flag alone misses ~6% of terminations (the IMU estimate crosses 60° a step before the true
    tilt does), so both count."""
    return bool(episode.get("fell")) or bool(episode.get("terminated"))


def evaluations(rows: list[dict], max_episode_steps: int) -> list[dict]:
    """Periodic evaluation rows grouped by the env-step count they were taken at, summarised."""
    exp = cumulative_experiment_time(rows)
    groups: dict[int, list[tuple[dict, float | None]]] = defaultdict(list)
    so_far = None  # the experiment time of the training episodes logged before this evaluation
    for r, t in zip(rows, exp):
        so_far = t if t is not None else so_far
        if r.get("eval") is True and "episode_length" in r:
            groups[int(r["env_steps"])].append((r, so_far))
    out = []
    for steps in sorted(groups):
        eps = [r for r, _ in groups[steps]]
        lengths = [int(r["episode_length"]) for r in eps]
        total = sum(lengths)
        speed = (sum(r.get("forward_speed_mean", 0.0) * n for r, n in zip(eps, lengths)) / total) if total else 0.0
        falls = sum(map(is_fall, eps))
        minutes = total * CONTROL_DT / 60.0
        times = [t for _, t in groups[steps] if t is not None]
        out.append({
            "env_steps": steps,
            "episodes": len(eps),
            "episode_length_mean": total / len(eps),
            "whole_episodes": all(n >= max_episode_steps for n in lengths) and falls == 0,
            "forward_speed_mean": speed,
            "falls": falls,
            "falls_per_min": falls / minutes if minutes else float("inf"),
            "per_step_reward": (sum(r.get("per_step_reward", 0.0) * n for r, n in zip(eps, lengths)) / total
                                if total else 0.0),
            "experiment_time_s": max(times) if times else None,
            "sgd_steps": eps[-1].get("sgd_steps"),
            "time_s": eps[-1].get("time"),
        })
    return out


def training_falls(rows: list[dict], up_to_env_steps: int | None = None) -> int:
    """Training episodes (evaluations excluded) that ended in a fall, logged at or before ``up_to_env_steps``: what
    a run costs a real robot, each one a fall on its armour and a scripted get-up."""
    return sum(1 for r in rows
               if r.get("eval") is False and "episode_length" in r
               and is_fall(r)
               and (up_to_env_steps is None or int(r["env_steps"]) <= up_to_env_steps))


def milestones(evals: list[dict], max_falls_per_min: float) -> dict:
    """The first evaluation that meets each criterion (None: not yet)."""
    tests = {"upright": lambda e: e["whole_episodes"]}
    for name, v in THRESHOLDS.items():
        tests[name] = lambda e, v=v: e["forward_speed_mean"] >= v and e["falls_per_min"] <= max_falls_per_min
    out = {}
    for name, test in tests.items():
        hit = next((e for e in evals if test(e)), None)
        out[name] = None if hit is None else {
            "env_steps": hit["env_steps"],
            "experiment_hours_at_20hz": hit["env_steps"] * CONTROL_DT / 3600.0,
            "run_experiment_hours": None if hit["experiment_time_s"] is None else hit["experiment_time_s"] / 3600.0,
            "wall_clock_hours": None if hit["time_s"] is None else hit["time_s"] / 3600.0,
            "forward_speed_mean": hit["forward_speed_mean"],
            "falls_per_min": hit["falls_per_min"],
            "episode_length_mean": hit["episode_length_mean"],
        }
    return out


def with_falls_to(point: dict | None, rows: list[dict]) -> dict | None:
    """``point`` (a dict with ``env_steps``, or None) with the training falls up to it added."""
    return None if point is None else {**point, "training_falls": training_falls(rows, point["env_steps"])}


def with_training_falls(points: dict, rows: list[dict]) -> dict:
    """``points`` (name -> a point or None), each with :func:`with_falls_to`."""
    return {k: with_falls_to(v, rows) for k, v in points.items()}


def training_curve(rows: list[dict], bucket: int) -> list[dict]:
    """Training episodes (exploration noise on) per ``bucket`` env steps: length, true speed, fall rate, reward."""
    groups: dict[int, list[dict]] = defaultdict(list)
    for r in rows:
        if r.get("eval") is False and "episode_length" in r:
            groups[int(r["env_steps"]) // bucket].append(r)
    out = []
    for k in sorted(groups):
        eps = groups[k]
        n = sum(int(r["episode_length"]) for r in eps) or 1
        out.append({
            "env_steps": (k + 1) * bucket,
            "episodes": len(eps),
            "episode_length_mean": n / len(eps),
            "forward_speed_mean": sum(r.get("forward_speed_mean", 0.0) * r["episode_length"] for r in eps) / n,
            "falls_per_min": (sum(map(is_fall, eps))
                              / (n * CONTROL_DT / 60.0)),
            "per_step_reward": sum(r.get("per_step_reward", 0.0) * r["episode_length"] for r in eps) / n,
        })
    return out


def throughput(rows: list[dict]) -> dict:
    learner = [r for r in rows if r.get("learner")]
    if not learner:
        return {}
    last = learner[-1]
    span = learner[-30:]
    return {
        "env_steps": last.get("env_steps"),
        "sgd_steps": last.get("sgd_steps"),
        "training_time_s": last.get("time"),
        "env_steps_per_s_recent": sum(r.get("env_steps_per_s", 0.0) for r in span) / len(span),
        "sgd_steps_per_s_recent": sum(r.get("sgd_steps_per_s", 0.0) for r in span) / len(span),
        "env_steps_per_s_overall": (last.get("env_steps", 0) / last["time"]) if last.get("time") else None,
    }


def analyse(run_dir: Path, max_falls_per_min: float, bucket: int) -> dict:
    config = json.loads((run_dir / "config.json").read_text()) if (run_dir / "config.json").exists() else {}
    max_steps = int(config.get("task", {}).get("max_episode_steps", 1000))
    rows = read_rows(run_dir)
    evals = evaluations(rows, max_steps)
    exp = [t for t in cumulative_experiment_time(rows) if t is not None]
    return {
        "run_dir": str(run_dir),
        "agent": config.get("train", {}).get("agent"),
        "config": config,
        "criteria": {
            "upright": f"every evaluation episode reaches the {max_steps}-step limit without a fall",
            **{k: f"true forward speed >= {v} m/s with <= {max_falls_per_min} falls/min"
               for k, v in THRESHOLDS.items()},
        },
        "milestones": with_training_falls(milestones(evals, max_falls_per_min), rows),
        "training_falls": training_falls(rows),
        "run_experiment_hours": (max(exp) / 3600.0) if exp else 0.0,
        "throughput": throughput(rows),
        "evaluations": evals,
        "training_curve": training_curve(rows, bucket),
        "machine": machine(),
        "date": time.strftime("%Y-%m-%d %H:%M %Z"),
    }


def machine() -> str:
    cpu = "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} cores"


# ----------------------------------------------------------------------------------------------------- figure
def plot(result: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    evals, train = result["evaluations"], result["training_curve"]
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    if train:
        x = [t["env_steps"] / 1e3 for t in train]
        ax1.plot(x, [t["forward_speed_mean"] for t in train], color="0.6", lw=1,
                 label="training episodes (noisy policy)")
        ax2.plot(x, [t["episode_length_mean"] for t in train], color="0.6", lw=1, label="training episodes")
    if evals:
        x = [e["env_steps"] / 1e3 for e in evals]
        ax1.plot(x, [e["forward_speed_mean"] for e in evals], "o-", color="C3", ms=4, label="evaluation (mean action)")
        ax2.plot(x, [e["episode_length_mean"] for e in evals], "o-", color="C3", ms=4, label="evaluation")
    fe = result.get("final_eval")
    if fe and fe.get("env_steps") is not None and "forward_speed_mean" in fe:
        x = fe["env_steps"] / 1e3
        ax1.plot([x], [fe["forward_speed_mean"]], "*", color="C0", ms=12,
                 label=f"wildwalk eval, {fe.get('episodes')} episodes")
        ax2.plot([x], [fe["episode_length_mean"]], "*", color="C0", ms=12, label="wildwalk eval")
    for v in THRESHOLDS.values():
        ax1.axhline(v, color="k", ls=":", lw=0.8)
    for name, m in result["milestones"].items():
        if m is not None:
            for ax in (ax1, ax2):
                ax.axvline(m["env_steps"] / 1e3, color="C2", ls="--", lw=0.8)
            ax1.annotate(name, (m["env_steps"] / 1e3, ax1.get_ylim()[1]), fontsize=8, ha="left", va="top",
                         rotation=90, color="C2")
    ax1.set_ylabel("true forward speed (m/s)")
    ax2.set_ylabel("episode length (steps)")
    ax2.set_xlabel("environment steps (thousands; 72k = 1 h at 20 Hz)")
    ax1.legend(loc="upper left", fontsize=8)
    ax2.legend(loc="upper left", fontsize=8)
    ax1.set_title(f"{result.get('agent')} agent: {Path(result['run_dir']).name} ({result['date']})", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write(result: dict, prefix: Path) -> None:
    prefix.parent.mkdir(parents=True, exist_ok=True)
    tmp = prefix.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(result, indent=2, sort_keys=True, default=str) + "\n")
    tmp.replace(prefix.with_suffix(".json"))
    try:
        plot(result, prefix.with_suffix(".png"))
    except Exception as exc:  # noqa: BLE001 — a figure must never stop the run
        print(f"(no figure: {exc})", file=sys.stderr)


def summary_line(result: dict) -> str:
    parts = []
    for name, m in result["milestones"].items():
        parts.append(f"{name}: " + ("not yet" if m is None else f"{m['env_steps']:,} steps "
                                    f"({m['experiment_hours_at_20hz']:.2f} h at 20 Hz)"))
    last = result["evaluations"][-1] if result["evaluations"] else None
    tail = "" if last is None else (f" | last eval @ {last['env_steps']:,}: {last['forward_speed_mean']:.3f} m/s, "
                                    f"len {last['episode_length_mean']:.0f}, {last['falls_per_min']:.1f} falls/min")
    return "; ".join(parts) + tail


# ----------------------------------------------------------------------------------------------------- driving
def wildwalk_cmd() -> list[str]:
    exe = Path(sys.executable).with_name("wildwalk")
    if exe.exists():
        return [str(exe)]
    found = shutil.which("wildwalk")
    return [found] if found else [sys.executable, "-m", "wildwalk.cli"]


def final_eval(run_dir: Path, episodes: int, seed: int, checkpoint: str | None = None) -> dict | None:
    cmd = wildwalk_cmd() + ["eval", "--run-dir", str(run_dir), "--episodes", str(episodes), "--context", "nominal",
                            "--seed", str(seed), "--json"]
    if checkpoint is not None:
        cmd += ["--checkpoint", checkpoint]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        print(proc.stderr[-2000:], file=sys.stderr)
        return None
    text = proc.stdout.strip()
    start = text.find("{")
    summary = json.loads(text[start:]) if start >= 0 else None
    if summary is not None and summary.get("steps"):
        summary["falls_per_min"] = summary.get("falls", 0) / (summary["steps"] * CONTROL_DT / 60.0)
    return summary


def parse_seeds(text: str | None) -> list[int] | None:
    """``--seeds 3`` means seeds 0, 1, 2; ``--seeds 4,7`` means exactly those (one seed alone: ``--seeds 0,``)."""
    if text is None:
        return None
    if "," in text:
        return [int(v) for v in text.split(",") if v.strip()]
    n = int(text)
    if n < 1:
        raise ValueError(f"--seeds must be >= 1 or a list like 0,1,2 (seed 0 alone: '0,'), got {text!r}")
    return list(range(n))


def drive_run(args, run_dir: Path, steps: int, extra: list[str]) -> dict:
    """Train one run (or continue it) with periodic evaluations, refreshing its report; then the closing eval."""
    prefix = (args.out if args.out and not args.seeds else run_dir / "learn_to_walk")

    def report() -> dict:
        result = analyse(run_dir, args.max_falls_per_min, args.bucket_steps)
        result["target_steps"] = steps
        old = prefix.with_suffix(".json")
        if old.exists():  # keep an earlier closing evaluation unless this one replaces it
            try:
                previous = json.loads(old.read_text())
                if previous.get("final_eval") is not None:
                    result["final_eval"] = previous["final_eval"]
            except (OSError, json.JSONDecodeError):
                pass
        write(result, prefix)
        return result

    def add_checkpoint_evals(result: dict) -> None:  # the 10-episode checkpoint evaluations, then the report again
        result["checkpoint_evals"] = evaluate_checkpoints(run_dir, args.eval_checkpoints, args.eval_seed,
                                                          args.max_falls_per_min, args.eval_checkpoints_every)
        write(result, prefix)
        if not args.seeds:
            write_table({run_seed(result): result}, args, prefix)

    if args.report_only:
        result = report()
        if args.eval_checkpoints:
            add_checkpoint_evals(result)
        return result
    if (run_dir / "config.json").exists():
        cfg = json.loads((run_dir / "config.json").read_text())
        if cfg.get("train", {}).get("agent") not in (None, args.agent):
            raise SystemExit(f"{run_dir} holds a {cfg['train']['agent']} run, not {args.agent}")

    def train_cmd() -> list[str]:
        cmd = wildwalk_cmd() + ["train", "--agent", args.agent, "--steps", str(steps), "--run-dir", str(run_dir),
                                "--quiet", "--eval-every-steps", str(args.eval_every_steps),
                                "--eval-episodes", str(args.eval_episodes)]
        if (run_dir / "config.json").exists():
            cmd.append("--resume")
        return cmd + extra

    def on_poll() -> bool:  # True: stop the run now (checkpoint first)
        result = report()
        print(time.strftime("%H:%M:%S ") + summary_line(result), flush=True)
        if args.stop_at != "none" and result["milestones"].get(args.stop_at) is not None:
            print(f"milestone {args.stop_at} reached: stopping the run (checkpoint first)", flush=True)
            return True
        return False

    run_dir.mkdir(parents=True, exist_ok=True)
    with (run_dir / "learn_to_walk.log").open("a") as log:
        returncode, interrupted, stopped_early = supervise(train_cmd, log, on_poll, args.poll_s, args.max_restarts)
    result = report()
    if args.final_eval_episodes > 0 and not interrupted and (run_dir / "checkpoints").exists():
        result["final_eval"] = final_eval(run_dir, args.final_eval_episodes, seed=12345)
        write(result, prefix)
    if args.eval_checkpoints:
        add_checkpoint_evals(result)
    print(summary_line(result))
    if result.get("final_eval"):
        fe = result["final_eval"]
        print(f"final eval ({fe.get('episodes')} episodes, nominal): {fe.get('forward_speed_mean', 0):.3f} m/s, "
              f"{fe.get('falls', 0)} falls ({fe.get('falls_per_min', 0):.2f}/min), "
              f"length {fe.get('episode_length_mean', 0):.0f}")
    print(f"wrote {prefix.with_suffix('.json')} and {prefix.with_suffix('.png')}")
    if interrupted:
        raise SystemExit(130)
    if returncode not in (0, 130) and not stopped_early:
        raise SystemExit(returncode if returncode > 0 else 128 - returncode)
    return result


def supervise(make_cmd, log, on_poll, poll_s: float, max_restarts: int) -> tuple[int, bool, bool]:
    """Run ``make_cmd()`` (the training command) to its end, calling ``on_poll()`` every ``poll_s`` (True: stop it
    with one SIGTERM, which lets it checkpoint); returns (exit code, interrupted by us, stopped by ``on_poll``).

    A run that dies by a signal we did not send — a segfault in the GL driver, the kernel's OOM kill — is resumed
    from its run directory by building the command again (``--resume`` then), up to ``max_restarts`` times: its
    episodes are on disk, so a crash costs at most the learner's steps since the last checkpoint, and a days-long
    run does not stop for one. An ordinary non-zero exit (a bad setting) is not retried: it would fail again.
    Ctrl-C / SIGTERM to this script is forwarded as exactly one SIGTERM; a second one kills the run at once."""
    interrupted: list[int] = []
    current: list[subprocess.Popen] = []

    def forward(signum, frame):
        if interrupted or not current:  # a second signal (or one before the run started): stop now
            if current:
                current[-1].kill()
            raise SystemExit(130)
        interrupted.append(signum)
        current[-1].send_signal(signal.SIGTERM)

    previous = (signal.signal(signal.SIGTERM, forward), signal.signal(signal.SIGINT, forward))
    stopped_early, restarts = False, 0
    try:
        while True:
            cmd = make_cmd()
            print(("resuming" if "--resume" in cmd else "starting") + ": " + " ".join(cmd), flush=True)
            # its own session: Ctrl-C in the terminal reaches this script only, which forwards exactly one SIGTERM
            current.append(subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, start_new_session=True))
            proc = current[-1]
            try:
                while proc.poll() is None:
                    time.sleep(poll_s)
                    if on_poll() and not stopped_early:
                        proc.send_signal(signal.SIGTERM)
                        stopped_early = True
            finally:
                if proc.poll() is None:
                    proc.wait()
            code = proc.returncode
            if code >= 0 or interrupted or stopped_early or restarts >= max_restarts:
                return code, bool(interrupted), stopped_early
            restarts += 1
            try:
                name = signal.Signals(-code).name
            except ValueError:
                name = f"signal {-code}"
            print(f"{time.strftime('%H:%M:%S')} the training process died by {name}: resuming it from its run "
                  f"directory (restart {restarts} of {max_restarts})", flush=True)
    finally:
        signal.signal(signal.SIGTERM, previous[0])
        signal.signal(signal.SIGINT, previous[1])


def _hours_at(result: dict, env_steps: int | None) -> float | None:
    """The run's experiment hours (get-ups, turns and pauses included) when it had collected ``env_steps``: from
    the periodic evaluation at or after that point."""
    if env_steps is None:
        return None
    later = [e for e in result.get("evaluations", []) if e["env_steps"] >= env_steps and e.get("experiment_time_s")]
    return None if not later else later[0]["experiment_time_s"] / 3600.0


def seeds_summary(per_seed: dict[int, dict]) -> dict:
    """Per milestone: every seed's env steps and experiment hours, their median and the worst (a seed that has not
    reached it counts as worse than any that has: the median is then None if half or more have not)."""
    import numpy as np

    out = {}
    names = ["upright", *THRESHOLDS]
    checkpoint_names = [f"checkpoint_eval_{n}" for n in THRESHOLDS]
    if all(r.get("checkpoint_evals") for r in per_seed.values()):
        names += checkpoint_names
    for name in names:
        def milestone(r):
            if name in checkpoint_names:
                return r["checkpoint_evals"]["milestones"].get(name.removeprefix("checkpoint_eval_")) or {}
            return r["milestones"].get(name) or {}

        steps = {s: milestone(r).get("env_steps") for s, r in per_seed.items()}
        hours = {s: milestone(r).get("run_experiment_hours", _hours_at(r, steps[s])) for s, r in per_seed.items()}
        reached = sorted(v for v in steps.values() if v is not None)
        n = len(steps)
        missing = n - len(reached)
        ordered = reached + [None] * missing  # not reached = worst
        if n % 2:
            median = ordered[n // 2]
        else:
            median = None if ordered[n // 2] is None else float(np.median(ordered[n // 2 - 1:n // 2 + 1]))
        out[name] = {
            "env_steps_per_seed": steps,
            "run_experiment_hours_per_seed": hours,
            "training_falls_per_seed": {s: milestone(r).get("training_falls") for s, r in per_seed.items()},
            "seeds_reached": len(reached),
            "seeds": n,
            "median_env_steps": median,
            "worst_env_steps": None if missing else max(reached),
        }
    return out


def plot_seeds(per_seed: dict[int, dict], summary: dict, path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    for i, (seed, r) in enumerate(sorted(per_seed.items())):
        ev = r["evaluations"]
        if not ev:
            continue
        x = [e["env_steps"] / 1e3 for e in ev]
        ax1.plot(x, [e["forward_speed_mean"] for e in ev], "o-", ms=3, color=f"C{i}", label=f"seed {seed}")
        ax2.plot(x, [min(e["falls_per_min"], 20.0) for e in ev], "o-", ms=3, color=f"C{i}", label=f"seed {seed}")
        ce = (r.get("checkpoint_evals") or {}).get("checkpoints") or []
        if ce:
            cx = [c["env_steps"] / 1e3 for c in ce]
            ax1.plot(cx, [c["forward_speed_mean"] for c in ce], "s", ms=6, mfc="none", color=f"C{i}",
                     label=f"seed {seed}: checkpoints, {r['checkpoint_evals']['episodes']}-episode eval")
            ax2.plot(cx, [min(c["falls_per_min"], 20.0) for c in ce], "s", ms=6, mfc="none", color=f"C{i}")
        m = ((r.get("checkpoint_evals") or {}).get("milestones") or {}).get("walk_0.25") or r["milestones"].get(
            "walk_0.25")
        if m is not None:
            ax1.axvline(m["env_steps"] / 1e3, color=f"C{i}", ls="--", lw=0.8)
    for v in THRESHOLDS.values():
        ax1.axhline(v, color="k", ls=":", lw=0.8)
    ax2.axhline(1.0, color="k", ls=":", lw=0.8)
    ax1.set_ylabel("true forward speed (m/s)\n(evaluation, mean action)")
    ax2.set_ylabel("falls per minute (evaluation,\nclipped at 20)")
    ax2.set_xlabel("environment steps (thousands; 72k = 1 h at 20 Hz)")
    med = summary.get("checkpoint_eval_walk_0.25", summary.get("walk_0.25", {})).get("median_env_steps")
    ax1.set_title(f"{title}: walk 0.25 m/s median {med if med is not None else 'not reached'} env steps", fontsize=10)
    ax1.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def evaluate_checkpoints(run_dir: Path, episodes: int, seed: int, max_falls_per_min: float,
                         every: int = 0) -> dict:
    """Every kept checkpoint of the run evaluated by ``wildwalk eval``'s code (``episodes`` nominal-court episodes
    from random starts, the policy's mean action, a robot no training actor used; cached in
    RUN/checkpoint_evals.json, :mod:`wildwalk.eval.selection`), and the first checkpoint that meets each walking
    criterion: the milestone the periodic 2-episode evaluations only hint at. With ``every`` > 0, only the first
    checkpoint past each multiple of ``every`` env steps (the same points on every seed and machine, however many
    checkpoints the clock added): what docs/learning.md's 10-episode tables evaluate."""
    from wildwalk.eval.selection import best_checkpoint, evaluate_checkpoints as evaluate_selected, first_meeting

    def show(name: str, row: dict) -> None:
        print(f"  {name}: {row['env_steps']:,} env steps, {row.get('forward_speed_mean') or 0:.3f} m/s, "
              f"{row.get('falls_per_min') or 0:.2f} falls/min", flush=True)

    training = read_rows(run_dir)
    # Each checkpoint with the training falls up to it: what any checkpoint chosen later (the best one within a
    # budget) cost the robot, without going back to the run's metrics.
    rows = [with_falls_to(r, training) for r in evaluate_selected(run_dir, episodes, seed, every=every,
                                                                  on_result=show)]
    first = {}
    for name, v in THRESHOLDS.items():
        hit = first_meeting(rows, v, max_falls_per_min)
        first[name] = None if hit is None else {"env_steps": hit["env_steps"], "forward_speed_mean":
                                                hit["forward_speed_mean"], "falls_per_min": hit["falls_per_min"]}
    best = best_checkpoint(rows, max_falls_per_min)
    steady = None if best is None else {k: best[k] for k in ("env_steps", "forward_speed_mean", "falls_per_min")}
    return {"episodes": episodes, "seed": seed, "every_env_steps": every or None, "checkpoints": rows,
            "milestones": with_training_falls(first, training), "best_steady": with_falls_to(steady, training)}


def up_to(checkpoints: list[dict], env_steps: int) -> list[dict]:
    """The evaluated checkpoints a run stopped at ``env_steps`` would have had: every one up to it and the first past
    it (where such a run writes its closing checkpoint)."""
    rows = sorted(checkpoints, key=lambda c: c.get("env_steps") or 0)
    inside = [c for c in rows if (c.get("env_steps") or 0) <= env_steps]
    return inside + [c for c in rows if (c.get("env_steps") or 0) > env_steps][:1]


def best_steady_summary(per_seed: dict[int, dict], target: float = THRESHOLDS["walk_0.25"],
                        within: int | None = None, max_falls_per_min: float = 1.0) -> dict | None:
    """Per seed the fastest evaluated checkpoint that falls at most the milestone's falls per minute, their median and
    the worst, and how far each misses ``target``: the number that says by how much a missed milestone is missed
    (a seed with no steady checkpoint counts 0 m/s). None unless every seed's checkpoints were evaluated.

    ``within``: only the checkpoints a run stopped at this many env steps would have — those up to it and the first
    past it (a run's closing checkpoint lands a few hundred steps past its target, as a longer run's first checkpoint
    past the mark does) — so that a run trained past the issue's budget (``--budget-steps``) is judged at the budget
    as well as at its end, from the same evaluations, at
    ``max_falls_per_min`` (the whole run's best steady checkpoint was chosen when its checkpoints were evaluated, at
    the same limit). Training falls per seed: those up to the chosen checkpoint (None for a checkpoint row that
    does not carry them)."""
    import statistics

    from wildwalk.eval.selection import best_checkpoint

    if not per_seed or not all(r.get("checkpoint_evals") for r in per_seed.values()):
        return None
    if within is None:
        best = {s: r["checkpoint_evals"].get("best_steady") for s, r in per_seed.items()}
    else:
        best = {s: best_checkpoint(up_to(r["checkpoint_evals"].get("checkpoints") or [], within), max_falls_per_min)
                for s, r in per_seed.items()}
    speed = {s: 0.0 if b is None else float(b["forward_speed_mean"]) for s, b in best.items()}
    worst = min(speed.values())

    def factor(v: float) -> float | None:  # target / speed: 2.0 = half the target speed; None: never moved
        return None if v <= 0 else target / v

    return {"target_speed": target, "within_env_steps": within, "speed_per_seed": speed,
            "env_steps_per_seed": {s: None if b is None else b["env_steps"] for s, b in best.items()},
            "falls_per_min_per_seed": {s: None if b is None else b["falls_per_min"] for s, b in best.items()},
            "training_falls_per_seed": {s: None if b is None else b.get("training_falls") for s, b in best.items()},
            "median_speed": statistics.median(speed.values()), "worst_speed": worst,
            "seeds_at_target": sum(v >= target for v in speed.values()),
            "short_by_best_seed": factor(max(speed.values())), "short_by_worst_seed": factor(worst)}


def checkpoint_table(per_seed: dict[int, dict], every: int, label: str = "", max_falls_per_min: float = 1.0) -> str:
    """The 10-episode checkpoint evaluations as a Markdown table for docs/learning.md: a row per seed, a column per
    ``every`` env steps (the first evaluated checkpoint in [k·every, (k+1)·every), as speed/falls per minute), the
    mean over those, the best steady one (fastest at ≤ the milestone's falls per minute, with its env steps) and the
    training falls the run took to get there (a real robot's cost; "?" where the result does not say)."""
    every = every or 10_000
    rows = {s: (r.get("checkpoint_evals") or {}).get("checkpoints") or [] for s, r in sorted(per_seed.items())}
    last = max((c["env_steps"] or 0 for cs in rows.values() for c in cs), default=0)
    marks = list(range(every, last + 1, every))
    lines = ["| run | " + " | ".join(f"{m // 1000}k" for m in marks) + f" | mean | best at ≤ {max_falls_per_min:g} fall/min "
             "| training falls to it / in all |",
             "|---" * (len(marks) + 4) + "|"]
    for seed, cs in rows.items():
        picked = []
        cells = []
        for m in marks:
            c = next((c for c in cs if m <= (c["env_steps"] or 0) < m + every), None)
            cells.append("" if c is None else f"{c['forward_speed_mean'] or 0:.3f}/{c['falls_per_min'] or 0:.2f}")
            if c is not None:
                picked.append(c)
        mean = ("" if not picked else f"{sum(c['forward_speed_mean'] or 0 for c in picked) / len(picked):.3f}/"
                f"{sum(c['falls_per_min'] or 0 for c in picked) / len(picked):.2f}")
        b = per_seed[seed]["checkpoint_evals"].get("best_steady") if per_seed[seed].get("checkpoint_evals") else None
        best = "—" if b is None else f"{b['forward_speed_mean']:.3f} ({b['env_steps'] // 1000}k)"
        total = per_seed[seed].get("training_falls")
        falls = ("—" if b is None else _count(b.get("training_falls"))) + " / " + _count(total)
        lines.append(f"| seed {seed}{', ' + label if label else ''} | " + " | ".join(cells)
                     + f" | {mean} | {best} | {falls} |")
    return "\n".join(lines) + "\n"


def _count(n: int | None) -> str:
    return "?" if n is None else f"{n:,}"


def run_seed(result: dict) -> int:
    """The seed a run was trained with (its config.json's), to label its row."""
    return int(((result.get("config") or {}).get("train") or {}).get("seed", 0))


def write_table(per_seed: dict[int, dict], args, prefix: Path) -> None:
    """PREFIX.md: :func:`checkpoint_table` of the evaluated checkpoints (nothing when none were evaluated)."""
    if any(r.get("checkpoint_evals") for r in per_seed.values()):
        prefix.parent.mkdir(parents=True, exist_ok=True)
        table = checkpoint_table(per_seed, args.eval_checkpoints_every, max_falls_per_min=args.max_falls_per_min)
        prefix.with_suffix(".md").write_text(table)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    command = " ".join(["python", "benchmarks/learn_to_walk.py", *argv])
    extra: list[str] = []
    if "--" in argv:
        i = argv.index("--")
        argv, extra = argv[:i], argv[i + 1:]
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("agent", choices=("blind", "vision", "pose"))
    p.add_argument("--steps", type=int, default=None,
                   help="env steps in total (default: 300k blind and pose, 1M vision)")
    p.add_argument("--run-dir", type=Path, required=True,
                   help="the run (created, or continued if it exists); with --seeds the parent of RUN/seed-K")
    p.add_argument("--seeds", default=None,
                   help="N (seeds 0..N-1) or a list 0,1,2: one run per seed, one after the other, in RUN/seed-K, "
                        "and a summary over seeds (median, worst) in RUN/learn_to_walk_seeds.json and .png")
    p.add_argument("--eval-every-steps", type=int, default=10_000, help="periodic evaluation (default: 10000)")
    p.add_argument("--eval-episodes", type=int, default=2, help="episodes per periodic evaluation (default: 2)")
    p.add_argument("--final-eval-episodes", type=int, default=10,
                   help="closing `wildwalk eval` episodes, nominal court (0: none; default 10)")
    p.add_argument("--max-falls-per-min", type=float, default=1.0, help="for the walking milestones (default: 1)")
    p.add_argument("--stop-at", choices=("none", "upright", "walk_0.1", "walk_0.25"), default="none",
                   help="stop training once this milestone is reached (default: train all --steps)")
    p.add_argument("--poll-s", type=float, default=30.0, help="how often the report is refreshed (default: 30)")
    p.add_argument("--bucket-steps", type=int, default=5000, help="training-curve resolution (default: 5000)")
    p.add_argument("--out", type=Path, default=None, help="output prefix (default: RUN/learn_to_walk)")
    p.add_argument("--report-only", action="store_true", help="analyse the run directory; train nothing")
    p.add_argument("--eval-checkpoints", type=int, default=0, metavar="N",
                   help="after training (or with --report-only), evaluate every kept checkpoint with N nominal "
                        "episodes (`wildwalk eval --checkpoint`, cached) and report the first that walks; the "
                        "seed summary then uses these milestones (default 0: off; keep checkpoints with "
                        "--keep-checkpoints 0)")
    p.add_argument("--eval-checkpoints-every", type=int, default=0, metavar="STEPS",
                   help="with --eval-checkpoints: only the first checkpoint past each multiple of STEPS env steps "
                        "(e.g. 10000 with --checkpoint-every-steps 10000; default 0: every kept checkpoint)")
    p.add_argument("--eval-seed", type=int, default=777, help="seed of those evaluations (default: 777)")
    p.add_argument("--budget-steps", type=int, default=150_000, metavar="STEPS",
                   help="with --seeds and --eval-checkpoints: also judge each seed's best steady checkpoint among "
                        "those at most STEPS env steps in (the reset-free target's budget; default: 150000)")
    p.add_argument("--max-restarts", type=int, default=5,
                   help="resume a training process that died by a signal (segfault, OOM kill) up to this many "
                        "times (default: 5)")
    args = p.parse_args(argv)
    try:
        args.seeds = parse_seeds(args.seeds)
    except ValueError as exc:
        p.error(str(exc))
    if args.seeds is not None and any(a == "--seed" or a.startswith("--seed=") for a in extra):
        p.error("--seeds sets each run's --seed: do not pass --seed after --")
    if args.budget_steps <= 0:
        p.error(f"--budget-steps {args.budget_steps}: env steps > 0")
    if args.eval_checkpoints_every < 0:
        p.error(f"--eval-checkpoints-every {args.eval_checkpoints_every}: env steps >= 0 (0: every checkpoint)")
    steps = args.steps or (1_000_000 if args.agent == "vision" else 300_000)
    if args.seeds is None:
        result = drive_run(args, args.run_dir, steps, extra)
        if args.report_only:
            print(summary_line(result))
        return 0
    per_seed: dict[int, dict] = {}
    prefix = args.out or args.run_dir / "learn_to_walk_seeds"
    for seed in args.seeds:
        run_dir = args.run_dir / f"seed-{seed}"
        if args.report_only and not (run_dir / "metrics.jsonl").exists():
            continue
        print(f"=== seed {seed}: {run_dir}", flush=True)
        per_seed[seed] = drive_run(args, run_dir, steps, extra + ["--seed", str(seed)])
        summary = seeds_summary(per_seed)
        aggregate = {"agent": args.agent, "seeds": sorted(per_seed), "target_steps": steps,
                     "criteria": {"checkpoint_eval_*": f"`wildwalk eval` of a kept checkpoint"
                                  + (f" (the first past each {args.eval_checkpoints_every} env steps)"
                                     if args.eval_checkpoints_every else "") + f", {args.eval_checkpoints}"
                                  f" nominal episodes, seed {args.eval_seed}: speed >= threshold, <= "
                                  f"{args.max_falls_per_min} falls/min" if args.eval_checkpoints else None,
                                  "other": "periodic evaluations during training (--eval-episodes each)"},
                     "milestones": summary,
                     "best_steady": best_steady_summary(per_seed),
                     "best_steady_within_budget": best_steady_summary(per_seed, within=args.budget_steps,
                                                                      max_falls_per_min=args.max_falls_per_min),
                     "machine": machine(), "date": time.strftime("%Y-%m-%d %H:%M %Z"),
                     "command": command,
                     "per_seed": {s: {"milestones": r["milestones"], "final_eval": r.get("final_eval"),
                                      "checkpoint_evals": r.get("checkpoint_evals"),
                                      "training_falls": r.get("training_falls"),
                                      "run_dir": r["run_dir"]} for s, r in per_seed.items()}}
        prefix.parent.mkdir(parents=True, exist_ok=True)
        prefix.with_suffix(".json").write_text(json.dumps(aggregate, indent=2, sort_keys=True, default=str) + "\n")
        plot_seeds(per_seed, summary, prefix.with_suffix(".png"), f"{args.agent} agent, seeds {sorted(per_seed)}")
        write_table(per_seed, args, prefix)
    for name, m in seeds_summary(per_seed).items():
        print(f"{name}: {m['seeds_reached']}/{m['seeds']} seeds; median {m['median_env_steps']}, worst "
              f"{m['worst_env_steps']} env steps; per seed {m['env_steps_per_seed']}")
    for key, label in (("best_steady", "best steady checkpoint"),
                       ("best_steady_within_budget", f"best steady checkpoint within {args.budget_steps:,} env steps")):
        steady = aggregate[key] if per_seed else None
        if steady is not None:
            print(f"{label}: {steady['seeds_at_target']}/{len(per_seed)} seeds at {steady['target_speed']} m/s; "
                  f"median {steady['median_speed']:.3f}, worst {steady['worst_speed']:.3f} m/s; per seed "
                  f"{steady['speed_per_seed']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
