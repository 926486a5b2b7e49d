"""``wildwalk show``: one picture of a simulated court from above beside what the robot's camera sees.

For a person to check any location and evaluation context at a glance (textures, walls, extra wall, where the
robot starts and which way it faces) without a display: it renders offscreen and writes a PNG. With a trained
policy (``--run-dir`` or ``--pretrained``) the robot first walks for ``--seconds`` under the policy's mean action,
and its true path is drawn on the court (for a film of it, ``wildwalk video``).
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from wildwalk.sim.locations import CONTEXTS, LOCATIONS


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--context", default="nominal", help=f"evaluation context: {' | '.join(CONTEXTS)}")
    parser.add_argument("--location", default="lab", help=f"location preset: {' | '.join(LOCATIONS)}")
    parser.add_argument("--seed", type=int, default=0, help="seed for textures, light and start pose")
    parser.add_argument("--episodes", type=int, default=1, help="draw this many episodes and show the last")
    parser.add_argument("--out", required=True, help="PNG file to write")
    from wildwalk.commands.policy_source import add_policy_source

    add_policy_source(parser, "show walking (its path is drawn on the court)")
    parser.add_argument("--seconds", type=float, default=20.0, help="with a policy: how long it walks (default: 20)")


def _court_to_pixels(xy: np.ndarray, extent: float, size: int) -> tuple[float, float]:
    """World (x, y) to top-down image (column, row): image x = world x, image up = world y."""
    return (xy[0] / extent + 1) / 2 * size, (1 - (xy[1] / extent + 1) / 2) * size


def run(args: argparse.Namespace) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from wildwalk.robot.sim_op3 import SimConfig, SimOP3
    from wildwalk.sim.arena import TOP_DOWN_FOVY

    path, env, walked = None, None, ""
    if args.run_dir is not None or args.pretrained is not None:
        path, env, walked = _walk(args)
        robot = env.unwrapped.robot
    else:
        config = SimConfig(location=args.location, context=args.context)  # ConfigError names a bad name
        robot = SimOP3(config, seed=args.seed)
    try:
        for _ in range(max(0, args.episodes - 1) if env is None else 0):
            robot.new_episode(teleport=True)
        size = 480
        top = robot.render_top_down(size)
        ego = robot.observe().image
        if ego is None:  # a blind run's robot has its camera off: render the view on request
            ego = robot.render_egocentric()
        pos, quat = robot.true_pose()
        layout = robot.world.layout
        camera_height = robot.model.cam_pos[robot.model.camera("top_down").id][2]
        extent = camera_height * math.tan(math.radians(TOP_DOWN_FOVY / 2))
        heading = 2 * math.atan2(quat[3], quat[0])

        fig, (ax_top, ax_ego) = plt.subplots(1, 2, figsize=(10, 5.4), dpi=100)
        ax_top.imshow(top)
        if path is not None:
            px = np.array([_court_to_pixels(p, extent, size) for p in path])
            ax_top.plot(px[:, 0], px[:, 1], color="yellow", linewidth=2)
        cx, cy = _court_to_pixels(pos[:2], extent, size)
        arrow = 0.12 * size
        ax_top.arrow(cx, cy, arrow * math.cos(heading), -arrow * math.sin(heading), color="red", width=3,
                     length_includes_head=True)
        ax_top.set_title(f"court {2 * layout.half_x:.1f} x {2 * layout.half_y:.1f} m from above (red: robot heading)",
                         fontsize=9)
        ax_ego.imshow(ego, interpolation="nearest")
        ax_ego.set_title(f"egocentric camera, {ego.shape[1]}x{ego.shape[0]} RGB", fontsize=9)
        for ax in (ax_top, ax_ego):
            ax.set_xticks([])
            ax.set_yticks([])
        look = robot.appearance
        fig.suptitle(f"location {args.location} · context {args.context} · seed {args.seed} · floor "
                     f"{look.get('floor_pattern')} · walls {look.get('wall_pattern')}{walked}", fontsize=11)
        fig.tight_layout()
        fig.savefig(args.out)
        plt.close(fig)
    finally:
        (env if env is not None else robot).close()
    print(f"wrote {args.out}")
    return 0


def _walk(args: argparse.Namespace):
    """Run the policy's mean action for ``--seconds`` in the run's simulated court; (true xy path, env, caption)."""
    from wildwalk.builders import build_env, load_policy
    from wildwalk.commands.policy_source import resolve_policy_source
    from wildwalk.errors import WildwalkError
    from wildwalk.eval.contexts import as_named_robot
    from wildwalk.eval.evaluate import load_run_config

    run_dir = resolve_policy_source(args)
    config = load_run_config(run_dir)
    if config.train.env != "op3-court":
        raise WildwalkError(f"show needs a run in the simulated OP3 court, not {config.train.env}")
    config = config.replace("train", location=args.location, context=args.context)
    config = as_named_robot(config)  # the context's robot, not the run's calibration on top
    env = build_env(config, seed=args.seed)
    policy, counters, _ = load_policy(run_dir, config, env)
    obs, info = env.reset(seed=args.seed)
    path, falls, steps = [info["eval"]["position"][:2]], 0, int(args.seconds / env.unwrapped.robot.control_dt)
    for _ in range(steps):
        obs, _, terminated, truncated, info = env.step(policy.act(obs, 0, deterministic=True))
        path.append(info["eval"]["position"][:2])
        if terminated or truncated:
            falls += int(terminated)
            obs, info = env.reset()  # a fall: it gets up by itself (the stand-up motion) and goes on
    distance = float(np.sum(np.linalg.norm(np.diff(np.array(path), axis=0), axis=1)))
    caption = (f"\n{run_dir.name} ({counters.get('env_steps', 0):,} env steps): {args.seconds:g} s walked, "
               f"{distance:.2f} m of path, {falls} fall{'' if falls == 1 else 's'} (yellow: true path)")
    return np.array(path), env, caption
