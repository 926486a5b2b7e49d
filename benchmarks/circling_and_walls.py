"""Does circling keep a blind gait off the walls, and what does a wall pay a gait that keeps stepping against it?

A blind OP3 cannot see the court's walls; the gaits that fall least in the nominal court are the ones that circle.
Two questions, both answered from what runs already keep (nothing is simulated):

1. **Circling and walls**: every cached 10-episode nominal evaluation of a checkpoint (``checkpoint_evals.json``,
   made by ``learn_to_walk.py --eval-checkpoints``) from ``--from-steps`` on, grouped by how fast the policy turns
   (``turn_rate_abs_mean``, rad/s, whichever way): per group the median speed, falls per minute and share of the
   episode's steps touching a wall, the share of falls at a wall, and how many of the group are steady (≤ 1 fall/min).
2. **What a wall pays**: the run's training episodes (``RUN/episodes/*.npz``; each keeps the simulator's per-step
   means beside what training used) from ``--from-steps`` on, grouped by the share of their steps touching a wall:
   the speed the reward paid (the no-slip estimate's term, m/s) against the true forward speed. The no-slip estimate
   reads the legs' motion under the torso, so a robot stepping in place against a wall is paid for some of it.

Usage::

    python benchmarks/circling_and_walls.py runs/tgabout/seed-0 runs/tgabout/seed-1 --out docs/circling_and_walls
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from wildwalk.eval.metrics import training_episode_truths
from wildwalk.eval.selection import MAX_FALLS_PER_MIN, NOMINAL, cached_rows

TURN_BINS = (0.0, 0.1, 0.2, 0.3, 0.45, float("inf"))  # rad/s
# share of an episode's steps touching a wall: (label, lo, hi), lo inclusive
WALL_BINS = (("none", 0.0, 1e-9), ("under 10 %", 1e-9, 0.1), ("10-30 %", 0.1, 0.3), ("30 % or more", 0.3, 1.0 + 1e-9))


def _bin_label(lo: float, hi: float) -> str:
    return f"[{lo:g}, {hi:g})" if np.isfinite(hi) else f"≥ {lo:g}"


def circling_table(runs: list[Path], episodes: int, seed: int, from_steps: int) -> list[dict]:
    """Cached nominal checkpoint rows from ``from_steps`` on, grouped by |turn rate|."""
    rows = [r for run in runs for r in cached_rows(run, NOMINAL, episodes, seed).values()
            if r.get("env_steps", 0) >= from_steps and r.get("turn_rate_abs_mean") is not None]
    out = []
    for lo, hi in zip(TURN_BINS[:-1], TURN_BINS[1:]):
        group = [r for r in rows if lo <= r["turn_rate_abs_mean"] < hi]
        if not group:
            continue
        falls = sum(r.get("falls") or 0 for r in group)
        out.append({"turn_rate": _bin_label(lo, hi), "checkpoints": len(group),
                    "speed_median": float(np.median([r["forward_speed_mean"] for r in group])),
                    "falls_per_min_median": float(np.median([r["falls_per_min"] for r in group])),
                    "wall_contact_median": float(np.median([r.get("wall_contact_fraction") or 0.0 for r in group])),
                    "falls_at_wall_share": (sum(r.get("falls_at_wall") or 0 for r in group) / falls) if falls else None,
                    "steady_share": float(np.mean([r["falls_per_min"] <= MAX_FALLS_PER_MIN for r in group]))})
    return out


def wall_pay_table(runs: list[Path], from_steps: int) -> list[dict]:
    """Training episodes grouped by their share of steps at a wall: paid against true speed (step-weighted)."""
    eps = np.asarray([(e.steps, e.wall_share, e.paid_speed, e.true_speed) for run in runs
                      for e in training_episode_truths(run) if e.policy_version >= from_steps], float).reshape(-1, 4)
    out = []
    for label, lo, hi in WALL_BINS:
        group = eps[(eps[:, 1] >= lo) & (eps[:, 1] < hi)]
        if not len(group):
            continue
        w = group[:, 0]
        out.append({"wall_share": label, "episodes": len(group),
                    "steps": int(w.sum()), "paid_speed": float(np.average(group[:, 2], weights=w)),
                    "true_speed": float(np.average(group[:, 3], weights=w))})
    return out


def markdown(circling: list[dict], pay: list[dict]) -> str:
    lines = ["| \\|turn rate\\| rad/s | checkpoints | median m/s | median falls/min | median share at a wall | "
             "falls at a wall | steady (≤ 1 fall/min) |", "|---|---|---|---|---|---|---|"]
    for r in circling:
        at_wall = "–" if r["falls_at_wall_share"] is None else f"{r['falls_at_wall_share']:.0%}"
        lines.append(f"| {r['turn_rate']} | {r['checkpoints']} | {r['speed_median']:.3f} | "
                     f"{r['falls_per_min_median']:.2f} | {r['wall_contact_median']:.0%} | {at_wall} | "
                     f"{r['steady_share']:.0%} |")
    lines += ["", "| training episodes' share of steps at a wall | episodes | steps | paid m/s | true m/s |",
              "|---|---|---|---|---|"]
    for r in pay:
        lines.append(f"| {r['wall_share']} | {r['episodes']} | {r['steps']:,} | {r['paid_speed']:.3f} | "
                     f"{r['true_speed']:.3f} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("runs", nargs="+", type=Path)
    p.add_argument("--from-steps", type=int, default=50_000, help="env steps (checkpoints) / policy version (training)")
    p.add_argument("--episodes", type=int, default=10, help="the cached evaluations' episodes (default 10)")
    p.add_argument("--seed", type=int, default=777, help="the cached evaluations' seed (default 777)")
    p.add_argument("--out", type=Path, required=True, help="PREFIX: writes PREFIX.json and PREFIX.md")
    args = p.parse_args(argv)
    missing = [str(r) for r in args.runs if not (r / "config.json").exists()]
    if missing:
        p.error(f"not a run directory (no config.json): {', '.join(missing)}")

    circling = circling_table(args.runs, args.episodes, args.seed, args.from_steps)
    pay = wall_pay_table(args.runs, args.from_steps)
    if not circling and not pay:
        p.error(f"nothing to read: no cached nominal evaluation and no training episode from {args.from_steps} on")
    command = "python benchmarks/circling_and_walls.py " + " ".join(sys.argv[1:] if argv is None else argv)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.with_suffix(".json").write_text(json.dumps(
        {"command": command, "from_steps": args.from_steps, "episodes": args.episodes, "seed": args.seed,
         "runs": [str(r) for r in args.runs], "circling": circling, "wall_pay": pay}, indent=2) + "\n")
    text = markdown(circling, pay)
    args.out.with_suffix(".md").write_text(text + f"\n\n`{command}`\n")
    print(text)
    print(f"wrote {args.out.with_suffix('.json')} and {args.out.with_suffix('.md')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
