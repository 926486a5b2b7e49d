"""How much of a blind gait's falling is the walls'? Its fast checkpoints evaluated again with the walls away.

A blind policy cannot see a wall, so its falls in the nominal 4 × 4 m court mix two failures: the gait falling on
its own, and the gait meeting a wall. The ``open`` context (walls 8 m farther out, starts inside the court as
nominal ones) removes the second. This script takes every checkpoint whose cached nominal evaluation (the one
``learn_to_walk.py --eval-checkpoints`` made) walks at least ``--min-speed``, evaluates it in ``open`` with the
same episodes and seed (cached in the run's checkpoint_evals.json under ``open/EPISODES@SEED``, so a rerun only
evaluates what is new) and writes one table of both.

Usage::

    python benchmarks/open_vs_nominal.py runs/tgterm/seed-0 runs/tgterm/seed-1 --min-speed 0.125 --out docs/X
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from wildwalk.eval.selection import NOMINAL, cached_rows, evaluate_checkpoints


def fast_checkpoints(run_dir: Path, episodes: int, seed: int, min_speed: float) -> dict[str, dict]:
    """The cached nominal rows of ``run_dir`` walking at least ``min_speed``, by checkpoint name."""
    nominal = cached_rows(run_dir, NOMINAL, episodes, seed)
    return {name: row for name, row in nominal.items() if (row.get("forward_speed_mean") or 0.0) >= min_speed}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("runs", nargs="+", type=Path)
    p.add_argument("--min-speed", type=float, default=0.125, help="m/s in the nominal evaluation (default 0.125)")
    p.add_argument("--episodes", type=int, default=10)
    p.add_argument("--seed", type=int, default=777)
    p.add_argument("--out", type=Path, required=True, help="PREFIX: writes PREFIX.json and PREFIX.md")
    args = p.parse_args(argv)

    rows = []
    for run in args.runs:
        fast = fast_checkpoints(run, args.episodes, args.seed, args.min_speed)
        if not fast:
            print(f"{run}: no checkpoint walks {args.min_speed} m/s in its cached nominal evaluations", file=sys.stderr)
            continue
        open_rows = {r["checkpoint"]: r for r in evaluate_checkpoints(run, args.episodes, args.seed, context="open",
                                                                      names=sorted(fast))}
        for name, nom in sorted(fast.items(), key=lambda kv: kv[1]["env_steps"]):
            opn = open_rows[name]
            rows.append({"run": str(run), "checkpoint": name, "env_steps": nom["env_steps"],
                         "nominal": {k: nom.get(k) for k in ("forward_speed_mean", "falls_per_min", "falls",
                                                              "falls_at_wall")},
                         "open": {k: opn.get(k) for k in ("forward_speed_mean", "falls_per_min", "falls")}})
            print(f"{run} {nom['env_steps']:>7,}: nominal {nom['forward_speed_mean']:.3f} m/s "
                  f"{nom['falls_per_min']:.2f}/min ({nom.get('falls_at_wall')}/{nom.get('falls')} at walls) -> "
                  f"open {opn['forward_speed_mean']:.3f} m/s {opn['falls_per_min']:.2f}/min")

    command = "python benchmarks/open_vs_nominal.py " + " ".join(sys.argv[1:] if argv is None else argv)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.with_suffix(".json").write_text(json.dumps(
        {"command": command, "episodes": args.episodes, "seed": args.seed, "min_speed": args.min_speed,
         "rows": rows}, indent=2) + "\n")
    lines = ["| run | env steps | nominal m/s / falls/min | falls at walls (nominal) | walls away m/s / falls/min |",
             "|---|---|---|---|---|"]
    for r in rows:
        n, o = r["nominal"], r["open"]
        lines.append(f"| {r['run']} | {r['env_steps']:,} | {n['forward_speed_mean']:.3f} / {n['falls_per_min']:.2f} "
                     f"| {n['falls_at_wall']} of {n['falls']} | {o['forward_speed_mean']:.3f} / "
                     f"{o['falls_per_min']:.2f} |")
    args.out.with_suffix(".md").write_text("\n".join(lines) + f"\n\n`{command}`\n")
    print(f"wrote {args.out.with_suffix('.json')} and {args.out.with_suffix('.md')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
