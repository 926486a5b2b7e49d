"""Would any sensor announce a fall more than half a second ahead? Roll one checkpoint's policy in its run's court
(with its training noise, or ``--deterministic`` for the mean action), record per step what the simulator knows and
the robot's observation lacks — actuator forces (what the OP3's servos report as present current), joint
velocities, the torso's true linear and angular velocity, the feet's contact normal force, contact count and the
torso height — and fit the held-out return probe of ``benchmarks/critic_calibration.py`` on the observation alone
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


def fit(episodes: list, gamma: float, hidden: tuple, extras: tuple[str, ...], sgd_steps: int = 6000, seed: int = 0,
        margin: int = 300) -> dict:
    """The held-out probe (critic_calibration's regressor) on the observation plus ``extras``. A cut-off episode's
    last ``margin`` steps are left out (their return's unknown tail: γ^300 < 0.05)."""
    cc = _load_calibration()
    import flax.linen as nn
    import jax
    import jax.numpy as jnp
    import optax

    from wildwalk.agents.dmpo.networks import LayerNormMLP

    parts = []
    for i, e in enumerate(episodes):
        n, fell = len(e), bool(e.discounts[-1] == 0)
        keep = np.arange(n) if fell else np.arange(max(0, n - margin))
        if n == 0 or not len(keep):
            continue
        g = cc.returns_to_go(np.asarray(e.rewards, np.float64), e.discounts, gamma)
        x = np.concatenate([np.asarray(e.observations["proprio"][:-1]).reshape(n, -1)]
                           + [np.asarray(e.extras[k]).reshape(n, -1) for k in extras], axis=1)
        parts.append((x[keep], np.asarray(e.actions)[keep], g[keep], (n - 1 - np.arange(n))[keep],
                      np.full(len(keep), fell), np.full(len(keep), i)))
    if len(parts) < 5:
        raise SystemExit(f"error: {len(parts)} usable episodes (falls, or cut-offs longer than {margin} steps); "
                         "the probe needs at least 5")
    x, a, g, left, fell, ep = (np.concatenate(c) for c in zip(*parts))
    rng = np.random.default_rng(seed)
    ids = np.unique(ep)
    held_out = np.isin(ep, rng.choice(ids, max(1, len(ids) // 5), replace=False))

    class Regressor(nn.Module):
        @nn.compact
        def __call__(self, obs, act):
            return nn.Dense(1)(LayerNormMLP(hidden)(jnp.concatenate([obs, act], axis=-1)))[:, 0]

    model, opt = Regressor(), optax.adam(3e-4)
    params = model.init(jax.random.PRNGKey(seed), x[:2], a[:2])
    state = opt.init(params)

    @jax.jit
    def step(params, state, xb, ab, gb):
        grad = jax.grad(lambda p: jnp.mean((model.apply(p, xb, ab) - gb) ** 2))(params)
        updates, state = opt.update(grad, state)
        return optax.apply_updates(params, updates), state

    train = np.flatnonzero(~held_out)
    for _ in range(sgd_steps):
        b = rng.choice(train, 256)
        params, state = step(params, state, x[b], a[b], g[b])
    pred, gt = np.asarray(jax.jit(model.apply)(params, x[held_out], a[held_out])), g[held_out]
    return {"extras": list(extras), "inputs": int(x.shape[1]), "episodes": int(len(ids)),
            "r2_held_out": float(1 - np.mean((pred - gt) ** 2) / np.var(gt)),
            "by_steps_before_fall": cc._by_fall_bins(pred, gt, left[held_out], fell[held_out])}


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
    groups = [(), *((k,) for k in EXTRAS), tuple(EXTRAS)]
    fits = [fit(episodes, gamma, hidden, g, margin=args.cutoff_margin) for g in groups]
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
