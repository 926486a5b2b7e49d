"""``wildwalk calibrate``: fit the simulated OP3 to one robot of a run by replaying its logged commands
(:mod:`wildwalk.health.calibrate`, ``mujoco.sysid``); writes a config ``wildwalk train --config`` accepts."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from wildwalk.errors import WildwalkError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--run-dir", type=Path, required=True, help="the run whose episodes to read")
    parser.add_argument("--robot", required=True, help="the robot to fit (as `wildwalk health` names it)")
    parser.add_argument("--out", type=Path, required=True, help="the config to write (JSON: its sim section)")
    parser.add_argument("--episodes", type=int, default=8, help="the robot's latest N episodes (default 8)")
    parser.add_argument("--segments", type=int, default=80, help="replayed segments, evenly spread (default 80)")
    parser.add_argument("--fit", default=None,
                        help="comma-separated parameters (default kp_scale,damping_scale,frictionloss_scale,"
                             "latency_s; also armature_scale, foot_friction_scale)")
    parser.add_argument("--no-offsets", action="store_true", help="do not fit the legs' encoder offsets")
    parser.add_argument("--max-iters", type=int, default=40, help="optimizer iterations (default 40)")
    parser.add_argument("--plot", type=Path, default=None, help="picture (default RUN/plots/calibrate-ROBOT.png)")


def run(args: argparse.Namespace) -> int:
    from wildwalk.health.calibrate import DEFAULT_FIT, SCALARS, calibrate, plot_calibration
    from wildwalk.health.run import robot_name, run_episodes

    fit = DEFAULT_FIT if args.fit is None else tuple(x.strip() for x in args.fit.split(",") if x.strip())
    unknown = [x for x in fit if x not in SCALARS]
    if unknown:
        raise WildwalkError(f"--fit {unknown[0]!r}: one of {', '.join(SCALARS)}")
    if not (args.run_dir / "episodes").is_dir():
        raise WildwalkError(f"{args.run_dir} has no episodes/ folder (not a run directory?)")
    robots: dict[str, list] = {}
    for info, signals in run_episodes(args.run_dir):
        robots.setdefault(robot_name(info), []).append(signals)
    if args.robot not in robots:
        raise WildwalkError(f"--robot {args.robot!r}: not in this run; robots: {', '.join(sorted(robots)) or 'none'}")
    episodes = robots[args.robot][-args.episodes:]
    try:
        result = calibrate(episodes, fit, offsets=not args.no_offsets, max_iters=args.max_iters,
                           max_segments=args.segments)
    except ValueError as exc:
        raise WildwalkError(f"{args.robot}: {exc}") from None
    sim = result.sim_options()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"sim": sim}, indent=1, sort_keys=True) + "\n")
    record = args.run_dir / f"calibration-{args.robot.replace('/', '_')}.json"
    record.write_text(json.dumps({"robot": args.robot, "episodes": len(episodes), **result.as_dict()}, indent=1,
                                 sort_keys=True) + "\n")
    picture = plot_calibration(result, args.plot or args.run_dir / "plots" /
                               f"calibrate-{args.robot.replace('/', '_')}.png", args.robot)
    print(f"{args.robot}: {len(episodes)} episodes, {result.segments} segments, {result.evaluations} replays in "
          f"{result.seconds:.0f} s")
    for name, value in result.values.items():
        half = result.intervals.get(name)
        print(f"  {name:20s} {value:9.4f}" + (f"  ± {half:.4f} (95 %)" if half is not None else ""))
    if result.offsets is not None:
        print("  leg encoder offsets (mrad): " + " ".join(f"{v * 1000:.0f}" for v in result.offsets[8:]))
    print("  replay residual, nominal model -> calibrated:")
    for key, unit, scale in (("upper_joints", "mrad", 1000), ("leg_joints", "mrad", 1000), ("joints", "mrad", 1000),
                             ("gyro", "rad/s", 1)):
        before, after = result.before[key] * scale, result.after[key] * scale
        print(f"    {key:14s} {before:8.3f} -> {after:8.3f} {unit}  (x{before / after:.2f} smaller)")
    print(f"{args.out}\n{record}\n{picture}")
    return 0
