"""Would any sensor announce a fall more than half a second ahead? Roll one checkpoint's policy in its run's court
(with its training noise, or ``--deterministic`` for the mean action), record per step what the simulator knows and
the robot's observation lacks — actuator forces (what the OP3's servos report as present current), joint
velocities, the torso's true linear and angular velocity, the feet's contact normal force, contact count and the
torso height — and fit the held-out return probe of ``benchmarks/critic_calibration.py`` (``probe_episodes``) on the observation alone
and with each of those appended.

Why: ``critic_calibration.py`` finds the critic blind to a fall until ~10 steps before it, and a regressor fitted to
the returns from the observation little better. If one of these quantities raised the probe's held-out R² on the
steps 10–100 before a fall, it would be worth sensing or estimating on the robot; if none does — not even the full
simulator state — the fall is not announced by the state at all (it is decided by what happens afterwards), and no
sensor or critic will price it earlier. The simulator quantities here are for this diagnosis only; nothing in
training reads them.

    python benchmarks/fall_precursors.py --run-dir runs/pair/s1-c --checkpoint ckpt-0000099797.msgpack --episodes 300 --out docs/fall_precursors_s1_control_100k
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

# What the simulator records beside the observation, per step (name -> width).
EXTRAS = {"effort": 20, "joint_velocity": 20, "torso_velocity": 6, "feet_contact": 3}


def _load_calibration():
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import critic_calibration  # noqa: E402  (a sibling script, not a package)

    return critic_calibration


def rollouts(run_dir: Path, checkpoint: str | None, episodes: int, deterministic: bool, seed: int) -> list:
    """Episodes of the checkpoint's policy with the simulator's extra quantities in ``extras``."""
    import gymnasium
    import mujoco

    from wildwalk.actor import Actor
    from wildwalk.builders import build_env, build_exploration, load_policy
    from wildwalk.config import RunConfig
    from wildwalk.types import STEP_ARRAYS

    class Record(gymnasium.Wrapper):
        def step(self, action):
            obs, reward, terminated, truncated, info = self.env.step(action)
            robot = self.env.unwrapped.robot
            d, feet = robot.data, robot.world.foot_geoms
            force, normal, touching = np.zeros(6), 0.0, 0
            for i in range(d.ncon):
                if d.contact[i].geom1 in feet or d.contact[i].geom2 in feet:
                    mujoco.mj_contactForce(robot.model, d, i, force)
                    normal, touching = normal + abs(force[0]), touching + 1
            info.setdefault(STEP_ARRAYS, {}).update(
                effort=d.actuator_force.copy(), joint_velocity=d.qvel[6:26].copy(), torso_velocity=d.qvel[0:6].copy(),
                feet_contact=np.array([normal, touching, d.qpos[2]]))
            return obs, reward, terminated, truncated, info

    config = RunConfig.load(run_dir / "config.json")
    if config.train.env != "op3-court":
        raise SystemExit(f"error: {run_dir} is not an OP3 court run ({config.train.env})")
    env = build_env(config, seed=seed)
    policy, _, _ = load_policy(run_dir, config, env, checkpoint)
    actor = Actor(Record(env), policy, None, actor_id=0, seed=seed, exploration=build_exploration(config))
    from tqdm import tqdm

    out = [actor.run_episode(deterministic=deterministic) for _ in tqdm(range(episodes), desc="episodes")]
    env.close()
    return out, config.dmpo.discount, tuple(config.dmpo.critic_hidden)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--run-dir", type=Path, required=True)
    p.add_argument("--checkpoint", default=None, help="a file of RUN/checkpoints (default: the newest)")
    p.add_argument("--episodes", type=int, default=300)
    p.add_argument("--deterministic", action="store_true", help="the mean action (as wildwalk eval), no noise")
    p.add_argument("--seed", type=int, default=4321, help="the court's and the noise's seed")
    p.add_argument("--cutoff-margin", type=int, default=300,
                   help="steps left out at the end of an episode cut off by the time limit (default: 300)")
    p.add_argument("--out", type=Path, required=True, help="PREFIX: writes PREFIX.json")
    args = p.parse_args(argv)
    if args.episodes < 5:
        p.error(f"--episodes {args.episodes}: at least 5 (a fifth is held out)")
    episodes, gamma, hidden = rollouts(args.run_dir, args.checkpoint, args.episodes, args.deterministic, args.seed)
    cc = _load_calibration()
    rewards = [np.asarray(e.rewards, np.float64) for e in episodes]  # paid as the run's task pays now: just rolled
    groups = [(), *((k,) for k in EXTRAS), tuple(EXTRAS)]
    fits = [cc.probe_episodes(episodes, rewards, gamma, hidden, g, margin=args.cutoff_margin) for g in groups]
    result = {"command": " ".join(["python", "benchmarks/fall_precursors.py", *argv]), "run_dir": str(args.run_dir),
              "checkpoint": args.checkpoint, "deterministic": args.deterministic, "episodes": len(episodes),
              "episodes_fell": int(sum(e.discounts[-1] == 0 for e in episodes)), "fits": fits}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.with_suffix(".json").write_text(json.dumps(result, indent=2) + "\n")
    for f in fits:
        bins = f["by_steps_before_fall"]
        cells = ", ".join(f"{k}: {v['q_mean']:.1f}/{v['g_mean']:.1f}" for k, v in bins.items())
        print(f"{'+'.join(f['extras']) or 'observation only':>50}: held-out R² {f['r2_held_out']:.2f} | {cells}")
    print(f"wrote {args.out.with_suffix('.json')}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
