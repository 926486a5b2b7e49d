"""Measure the stand-up controller: out of N random falls in simulation, how many end standing within 3 attempts.

The falls are the ones training produces: the blind environment, in the default reset-free mode, driven by a
uniformly random policy (through the same scaling, filter and clipping as any policy) until an episode terminates
by inclination; the next ``reset()`` runs the stand-up controller, whose report (``info["standup"]``) is counted.
A fall whose get-up fails three times counts as a failure (the simulator then teleports the robot, as a person
would pick up the real one). Falls happen wherever the random walk leads — against walls and on the sides too.

Run:  python -m wildwalk.task.standup_eval --falls 200 --seed 0 [--context robot3] [--json]
      python -m wildwalk.task.standup_eval --court-size 1.5 --start-margin 0.25   (falls against the walls)

Measured 2026-12-13 with the ROBOTIS pages as decoded (no keyframe changes), 35 s per run on one core:
200/200 (seed 0, lab, nominal; 138 front / 62 back, 10 touching a wall, all on the first attempt),
200/200 (seed 1, robot3), 200/200 (seed 2, 1.5 m court, 34 falls touching a wall, one needing a second attempt).
"""

from __future__ import annotations

import argparse
import collections
import json
import math
import sys
import time
from typing import Any

import numpy as np

from wildwalk.sim.locations import DEFAULT_CONTEXT, DEFAULT_LOCATION
from wildwalk.task.config import TaskConfig


def measure_standup_rate(
    falls: int = 200,
    seed: int = 0,
    location: str = DEFAULT_LOCATION,
    context: str = DEFAULT_CONTEXT,
    config: TaskConfig | None = None,
    max_steps_without_fall: int = 400,
    progress: bool = False,
    sim_options: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Returns {"falls", "success", "rate", "attempts_histogram", "pages", "mean_duration_s", ...}."""
    from wildwalk.task.env import OP3CourtEnv

    config = TaskConfig() if config is None else config
    env = OP3CourtEnv(agent="blind", location=location, context=context, seed=seed, config=config,
                      sim_options=sim_options)
    rng = np.random.default_rng(seed + 1)
    reports: list[dict[str, Any]] = []
    wall_falls = 0
    first_pages: collections.Counter[str] = collections.Counter()
    start = time.time()
    try:
        env.reset(seed=seed)
        while len(reports) < falls:
            steps, fell, touched_wall = 0, False, False
            while steps < max_steps_without_fall:
                _, _, terminated, truncated, info = env.step(rng.uniform(-1.0, 1.0, 20).astype(np.float32))
                steps += 1
                touched_wall = touched_wall or info["eval"]["wall_contact"]  # PRIVILEGED: for the statistics only
                if terminated:
                    fell = True
                    break
                if truncated:
                    break
            _, info = env.reset()
            if not fell:
                continue
            rep = info["standup"]
            if rep is None:  # terminated, but the robot had come back up by itself: not a fall to get up from
                continue
            reports.append(rep)
            wall_falls += touched_wall
            first_pages[str(rep["pages"][0]) if rep["pages"] else "none"] += 1
            if progress and len(reports) % 10 == 0:
                ok = sum(r["success"] for r in reports)
                print(f"{len(reports)} falls, {ok} stood up ({ok / len(reports):.1%}), {time.time() - start:.0f} s",
                      file=sys.stderr, flush=True)
    finally:
        env.close()
    ok = [r for r in reports if r["success"]]
    attempts = collections.Counter(r["attempts"] for r in reports if r["success"])
    return {
        "falls": len(reports),
        "success": len(ok),
        "rate": len(ok) / max(1, len(reports)),
        "attempts_histogram": {str(k): attempts[k] for k in sorted(attempts)},  # successes by attempts needed
        "first_page": dict(first_pages),
        "failed_initial_inclination_deg": [round(math.degrees(r["initial_inclination"]), 1)
                                           for r in reports if not r["success"]],
        "falls_touching_a_wall": wall_falls,
        "mean_duration_s": float(np.mean([r["duration_s"] for r in reports])) if reports else 0.0,
        "seed": seed,
        "location": location,
        "context": context,
        "wall_time_s": time.time() - start,
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--falls", type=int, default=200)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--location", default=DEFAULT_LOCATION)
    p.add_argument("--context", default=DEFAULT_CONTEXT)
    p.add_argument("--court-size", type=float, default=None, help="square court side (m); small = falls at walls")
    p.add_argument("--start-margin", type=float, default=None, help="closest start to a wall (m)")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    sim_options: dict[str, Any] = {}
    if args.court_size is not None:
        sim_options["court_size"] = (args.court_size, args.court_size)
    if args.start_margin is not None:
        sim_options["start_margin"] = args.start_margin
    result = measure_standup_rate(args.falls, args.seed, args.location, args.context, progress=not args.json,
                                  sim_options=sim_options)
    if args.json:
        print(json.dumps(result))
    else:
        print(f"stood up after {result['success']} of {result['falls']} random falls: {result['rate']:.1%} "
              f"(successes by attempts: {result['attempts_histogram']}, first page: {result['first_page']}, "
              f"mean get-up time {result['mean_duration_s']:.1f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
