"""Measure ``wildwalk health``'s false-alarm rate on nominal robots and what it finds on faulty ones.

    python benchmarks/health_thresholds.py [--out DIR] [--nominal 6] [--episodes 8] [--steps 300]

Probe episodes (:mod:`wildwalk.health.probe`: noise about walk-ready through the real task and actor) are collected
once into ``DIR/episodes`` (later calls reuse them): ``--nominal`` nominal robots (each its own seed: its own
sensor noise, gyro bias, starts), and three faulty ones — ``robot3`` (worn: friction loss x1.8, damping x1.15,
kp x0.9, encoder offsets, foot friction x0.85), ``loose-knee`` (0.05 rad of backlash on the left knee) and
``slow-link`` (nominal, 35 ms command latency instead of 20). Then:

* fleet, nominal only: every nominal robot against the median of the other nominal robots — every flag is a
  false alarm;
* fleet, mixed: the faulty robots with half of the nominal ones — flags on the faulty robots are detections,
  flags on the nominal ones false alarms;
* history: each robot's last window against its own first (no robot changes during the run, so every flag is a
  false alarm).

Prints, per metric, the largest nominal departure as a fraction of what the tolerance allows (below 1: no alarm),
the false-alarm counts over (robot, joint, metric) tests, and the joints flagged on each faulty robot.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from wildwalk.health.assess import TOLERANCES, assess
from wildwalk.health.run import assess_episodes, run_episodes
from wildwalk.robot.base import JOINT_NAMES

FAULTY = {"robot3": ("robot3", {}), "loose-knee": ("loose-knee", {}), "slow-link": ("nominal", {"latency_s": 0.035})}


def collect(out: Path, nominal: int, episodes: int, steps: int) -> None:
    from wildwalk.health.probe import probe_episodes
    from wildwalk.replay import EpisodeStore

    store = EpisodeStore(out / "episodes")
    have = {info.get("robot") for _, _, info in store.headers()}
    robots = {f"nominal-{i}": ("nominal", {}, 100 + i) for i in range(nominal)}
    robots.update({name: (ctx, opts, 200 + i) for i, (name, (ctx, opts)) in enumerate(FAULTY.items())})
    for name, (context, options, seed) in robots.items():
        if name in have:
            continue
        t = time.time()
        for episode in probe_episodes(context, episodes, steps, seed=seed, robot=name, sim_options=options):
            store.write(episode)
        print(f"collected {name}: {episodes} episodes in {time.time() - t:.0f} s", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", type=Path, default=Path("/tmp/wildwalk-health-probe"))
    parser.add_argument("--nominal", type=int, default=10)
    parser.add_argument("--episodes", type=int, default=8)
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--block-steps", type=int, default=300)
    parser.add_argument("--window", type=int, default=3)
    args = parser.parse_args()
    collect(args.out, args.nominal, args.episodes, args.steps)
    episodes = list(run_episodes(args.out))
    report = assess_episodes(episodes, args.block_steps, args.window)
    robots = report.robots
    nominal = sorted(r for r in robots if r.startswith("nominal-"))
    tests_per_robot = len(JOINT_NAMES) * len(TOLERANCES)

    # worst nominal departure per metric, as a fraction of the allowed departure (fleet of nominal robots only)
    from wildwalk.health.assess import fleet_reference, scores

    worst = {m: 0.0 for m in TOLERANCES}
    for name in nominal:
        ref = fleet_reference([robots[o].current for o in nominal if o != name])
        for metric, (score, _) in scores(robots[name].current, *ref).items():
            worst[metric] = max(worst[metric], float(np.nanmax(score)))
    print("\nlargest nominal departure / allowed (fleet of nominal robots):")
    for metric, value in worst.items():
        tol = TOLERANCES[metric]
        legs = f", x{tol.legs:g} on the legs" if tol.legs != 1 else ""
        print(f"  {metric:18s} {value:5.2f}   (tolerance {tol.absolute:g} + {tol.relative:g} x |reference|{legs})")

    only_nominal = assess({n: (robots[n].current, None) for n in nominal})
    print(f"\nfleet, nominal only: {len(only_nominal)} false alarms in {len(nominal) * tests_per_robot} tests "
          f"({len(nominal)} robots x 20 joints x {len(TOLERANCES)} metrics)")
    for f in only_nominal:
        print(f"  false alarm {f.robot} {f.joint} {f.metric}: {f.value:.4g} vs {f.reference:.4g} (score {f.score:.2f})")

    half = nominal[: max(3, len(nominal) // 2)]
    mixed_names = half + [r for r in FAULTY if r in robots]
    mixed = assess({n: (robots[n].current, None) for n in mixed_names})
    false = [f for f in mixed if f.robot in half]
    print(f"\nfleet, mixed ({', '.join(mixed_names)}): {len(false)} false alarms on nominal robots in "
          f"{len(half) * tests_per_robot} tests")
    for f in false:
        print(f"  false alarm {f.robot} {f.joint} {f.metric}: {f.value:.4g} vs {f.reference:.4g} (score {f.score:.2f})")
    for name in FAULTY:
        mine = [f for f in mixed if f.robot == name]
        joints = sorted({f.joint for f in mine}, key=JOINT_NAMES.index)
        print(f"  {name}: {len(joints)} joints flagged: " + ", ".join(
            f"{j} ({'/'.join(sorted({f.metric for f in mine if f.joint == j}))})" for j in joints))

    history = [f for f in report.flags if f.against == "history"]
    with_history = [n for n, r in robots.items() if r.baseline is not None]
    print(f"\nhistory: {len(history)} false alarms in {len(with_history) * tests_per_robot} tests "
          f"({len(with_history)} robots)")
    for f in history:
        print(f"  false alarm {f.robot} {f.joint} {f.metric}: {f.value:.4g} vs {f.reference:.4g} (score {f.score:.2f})")


if __name__ == "__main__":
    main()
