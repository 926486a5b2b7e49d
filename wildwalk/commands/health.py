"""``wildwalk health``: per robot and joint, servo health from a run's episodes; flags, ``RUN/health.json`` and a
picture (:mod:`wildwalk.health`)."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from wildwalk.errors import WildwalkError

# what the per-joint table shows: (metric, header, scale, format)
_COLUMNS = (("tracking_rms", "track mrad", 1000, ".1f"), ("tracking_rms_comp", "comp mrad", 1000, ".1f"),
            ("stiffness", "ω rad/s", 1, ".1f"), ("damping_ratio", "ζ", 1, ".2f"), ("delay_ms", "delay ms", 1, ".1f"),
            ("dead_band", "dead mrad", 1000, ".1f"), ("static_error", "static mrad", 1000, ".1f"))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from wildwalk.health.run import BLOCK_STEPS, WINDOW

    parser.add_argument("--run-dir", type=Path, required=True, help="the run whose episodes to read")
    parser.add_argument("--robot", default=None,
                        help="show this robot's joints in detail (all robots are read: the fleet is the reference)")
    parser.add_argument("--block-steps", type=int, default=BLOCK_STEPS,
                        help=f"steps pooled into one estimate (default {BLOCK_STEPS})")
    parser.add_argument("--window", type=int, default=WINDOW,
                        help=f"blocks in the current and the baseline window (default {WINDOW})")
    parser.add_argument("--plot", type=Path, default=None, help="picture (default RUN/plots/health.png)")
    parser.add_argument("--json", action="store_true", help="print the whole result as JSON")


def _fmt(value, scale: float, spec: str) -> str:
    return "–" if value is None or not math.isfinite(value) else format(value * scale, spec)


def run(args: argparse.Namespace) -> int:
    from wildwalk.health.plot import plot_health
    from wildwalk.health.run import HEALTH_FILE, assess_run
    from wildwalk.robot.base import JOINT_NAMES

    if not (args.run_dir / "episodes").is_dir():
        raise WildwalkError(f"{args.run_dir} has no episodes/ folder (not a run directory?)")
    if args.block_steps < 100 or args.window < 1:
        raise WildwalkError("--block-steps must be >= 100 and --window >= 1")
    report = assess_run(args.run_dir, args.block_steps, args.window)
    if not report.robots:
        raise WildwalkError(f"{args.run_dir}: no training episodes with joint signals (an OP3 court run?)")
    if args.robot is not None and args.robot not in report.robots:
        raise WildwalkError(f"--robot {args.robot!r}: not in this run; robots: {', '.join(sorted(report.robots))}")
    saved = report.save(args.run_dir / HEALTH_FILE)
    picture = plot_health(report, args.plot or args.run_dir / "plots" / "health.png",
                          [args.robot] if args.robot else None)
    if args.json:
        print(json.dumps(report.as_dict(), indent=1, sort_keys=True))
        return 0
    for name in sorted(report.robots):
        if args.robot is not None and name != args.robot:
            continue
        r = report.robots[name]
        mine = [f for f in report.flags if f.robot == name]
        refs = ["fleet" if len(report.robots) >= 3 else None, "history" if r.baseline is not None else None]
        against = " and ".join(x for x in refs if x) or "nothing (needs two other robots or 2 x window blocks)"
        print(f"{name}: {r.steps:,} steps in {len(r.blocks)} blocks; compared with {against}; "
              f"{len({f.joint for f in mine})} joints flagged")
        for f in mine:
            print(f"  FLAG {f.joint:12s} {f.metric:18s} {f.value:9.4g} vs {f.against} {f.reference:9.4g} "
                  f"(allowed ±{f.allowed:.3g}, score {f.score:.1f})")
        if args.robot is not None:
            print("  " + f"{'joint':12s}" + "".join(f"{h:>12s}" for _, h, _, _ in _COLUMNS))
            for j, joint in enumerate(JOINT_NAMES):
                cells = "".join(f"{_fmt(r.current.value[m][j], s, spec):>12s}" for m, _, s, spec in _COLUMNS)
                print(f"  {joint:12s}{cells}")
    print(f"{saved}\n{picture}")
    return 0
