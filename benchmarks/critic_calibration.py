"""Does the critic know what its actions are worth? Q(o_t, a_t) of one checkpoint's critic against the discounted
returns that actually followed, on the training episodes the learner had collected last before that checkpoint.

Why: a critic that overestimates the states before a fall makes the policy walk into falls it does not price —
what fast-but-falling policies look like from the outside — and a bug in the TD target (a discount, a terminal
flag, a support) shows up the same way. The training reward and the eval speed do not show it; this does.

Per step t of each episode: Q_t, the mean of the online critic's return distribution at (o_t, a_t), and
G_t = Σ_{k≥t} γ^{k−t} r_k over the rest of the episode — exact after a fall (discount 0 at the terminal step);
after a time-limit cut-off the episode's unknown tail is the critic's own value at the last observation with the
policy's mean action, γ^{T−t} weighted (the part the critic cannot be checked on; it shrinks with distance from the
end). The rewards are those the run's task pays now (recomputed from the stored reward inputs, as the learner does
on a resume). G_t follows the behaviour policy (the mean plus acting noise), Q_t the learner's target policy: a
critic learned from that data should sit close above G_t, not tens of return units away.

With ``--source eval`` the episodes are instead the checkpoint's own ``wildwalk eval`` episodes (its mean action,
no noise; RUN/eval_episodes, nominal court): G_t then follows the deterministic policy that the milestone judges,
so Q − G there is the critic's error about that policy rather than about the noisy one that collected the data.

With ``--probe-episodes N`` it also asks whether a critic *could* know: a fresh regressor of the critic's shape
(the same LayerNorm MLP, one output) is fitted by plain regression to G_t of the last N episodes of the source (the
falls, and the cut-off ones only ≥ 300 steps before their end, where the unknown tail is < 5% of G) and scored on
a fifth of the episodes it never saw. If it cannot tell the steps 10–100 before a fall from the rest either, the
observation does not hold what precedes a fall that far ahead under the behaviour policy — no TD learner will
price it — and the remedy lies in what the robot senses or does, not in the critic's training.

Reported: mean Q − G over all steps, over the steps of episodes that end in a fall, and by steps left before the
fall (the steps that decide whether a gait is priced right); JSON + PNG.

    python benchmarks/critic_calibration.py --run-dir runs/pair/s1-n1 --checkpoint ckpt-0000099931.msgpack --episodes 40 --out docs/critic_calibration_s1_n1_100k
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

# Steps-left-before-the-fall bins of the report (the last bin is open).
FALL_BINS = (0, 10, 30, 100, 300)


def returns_to_go(rewards: np.ndarray, discounts: np.ndarray, gamma: float, tail_value: float = 0.0) -> np.ndarray:
    """G_t = r_t + γ d_t G_{t+1}, with G_T = ``tail_value`` (0 after a terminal step: d = 0 there)."""
    out = np.empty(len(rewards), dtype=np.float64)
    g = float(tail_value)
    for t in range(len(rewards) - 1, -1, -1):
        g = float(rewards[t]) + gamma * float(discounts[t]) * g
        out[t] = g
    return out


def eval_episodes(run_dir: Path, checkpoint: str, count: int) -> list[Path]:
    """The last ``count`` nominal-court ``wildwalk eval`` episodes of ``checkpoint`` (its mean action)."""
    from wildwalk.replay.store import EpisodeStore

    found = [path for path, _, info in EpisodeStore(run_dir / "eval_episodes").headers()
             if info.get("checkpoint") == checkpoint and info.get("context") in (None, "nominal")]
    return found[-count:]


def last_episodes(run_dir: Path, env_steps: int, count: int) -> list[Path]:
    """The last ``count`` training episodes the learner had counted when it stood at ``env_steps``."""
    from wildwalk.replay.store import EpisodeStore

    kept, total = [], 0
    for path, length, info in EpisodeStore(run_dir / "episodes").headers():
        if info.get("eval"):
            continue
        if total + length > env_steps:
            break
        total += length
        kept.append(path)
    return kept[-count:]


class Scorer:
    """The checkpoint's online encoder, policy and critic, as two jitted functions (Q at given actions, and the
    value at the policy's mean action)."""

    def __init__(self, config, env, learner_state: dict):
        import jax

        from wildwalk.builders import build_networks

        nets = build_networks(config, env)
        params = learner_state["params"]

        def q(obs, act):
            features = nets.encoder.apply(params["encoder"], obs)
            return nets.critic_value(params["critic"], features, act)

        def v_mean(obs):
            mean, _ = nets.policy.apply(params["policy"], nets.encoder.apply(params["encoder"], obs))
            return q(obs, mean)

        self.q, self.v_mean = jax.jit(q), jax.jit(v_mean)


def calibrate(run_dir: Path, checkpoint: str | None, episodes: int, source: str = "training") -> dict:
    from wildwalk.builders import build_env
    from wildwalk.config import RunConfig
    from wildwalk.replay.store import EpisodeStore
    from wildwalk.training.checkpoint import CheckpointDir

    config = RunConfig.load(run_dir / "config.json")
    ckpt_dir = CheckpointDir(run_dir / "checkpoints", keep=0)
    found = ckpt_dir.load(checkpoint) if checkpoint else ckpt_dir.load_latest()
    if found is None:
        raise SystemExit(f"error: {run_dir} has no readable checkpoint")
    state, path = found
    counters = state["counters"]
    env = build_env(config, seed=0)
    try:
        scorer = Scorer(config, env, state["learner"])
    finally:
        env.close()
    gamma = config.dmpo.discount
    if source == "eval":
        store, paths = EpisodeStore(run_dir / "eval_episodes"), eval_episodes(run_dir, path.name, episodes)
    else:
        store, paths = EpisodeStore(run_dir / "episodes"), last_episodes(run_dir, int(counters["env_steps"]), episodes)
    rows, per_episode = [], []
    for ep_path in paths:
        episode = store.load(ep_path)
        if episode is None or len(episode) == 0:
            continue
        rewards = paid_as_now(episode, config)
        obs = {k: np.asarray(v) for k, v in episode.observations.items()}
        q = np.asarray(scorer.q({k: v[:-1] for k, v in obs.items()}, np.asarray(episode.actions)))
        fell = bool(episode.discounts[-1] == 0)
        tail = 0.0 if fell else float(np.asarray(scorer.v_mean({k: v[-1:] for k, v in obs.items()}))[0])
        g = returns_to_go(rewards, episode.discounts, gamma, tail)
        left = np.arange(len(episode))[::-1]  # steps after this one until the episode's end
        per_episode.append({"file": ep_path.name, "steps": len(episode), "fell": fell,
                            "q_mean": float(q.mean()), "g_mean": float(g.mean()), "bias": float((q - g).mean())})
        rows.append((q, g, left, np.full(len(episode), fell)))
    if not rows:
        raise SystemExit(f"error: {run_dir} holds no {source} episode of {path.name}"
                         + (" (run `wildwalk eval --run-dir RUN --checkpoint NAME` first)" if source == "eval" else ""))
    q, g, left, fell = (np.concatenate(x) for x in zip(*rows))
    bins = _by_fall_bins(q, g, left, fell)
    return {"run_dir": str(run_dir), "checkpoint": path.name, "source": source, "env_steps": int(counters["env_steps"]),
            "discount": gamma, "episodes": len(per_episode), "steps": int(len(q)),
            "episodes_fell": int(sum(e["fell"] for e in per_episode)),
            "bias_all": float((q - g).mean()), "bias_fell": float((q[fell] - g[fell]).mean()) if fell.any() else None,
            "q_mean": float(q.mean()), "g_mean": float(g.mean()), "by_steps_before_fall": bins,
            "per_episode": per_episode, "_points": (q, g, left, fell)}


def _by_fall_bins(pred: np.ndarray, g: np.ndarray, left: np.ndarray, fell: np.ndarray) -> dict:
    bins = {}
    for lo, hi in zip(FALL_BINS, (*FALL_BINS[1:], None)):
        sel = fell & (left >= lo) & (left < hi if hi is not None else True)
        if sel.any():
            bins[f"{lo}-{hi if hi is not None else ''}"] = {"steps": int(sel.sum()), "q_mean": float(pred[sel].mean()),
                                                             "g_mean": float(g[sel].mean()),
                                                             "bias": float((pred[sel] - g[sel]).mean())}
    return bins


def probe(run_dir: Path, env_steps: int, episodes: int, sgd_steps: int = 6000, seed: int = 0,
          checkpoint: str | None = None) -> dict:
    """Fit a fresh critic-shaped regressor (o_t, a_t) → G_t on 4/5 of the last ``episodes`` training episodes
    (or, with ``checkpoint``, of that checkpoint's eval episodes) by plain regression; its held-out R² and its
    Q − G by steps left before a fall (see the module docstring)."""
    from wildwalk.config import RunConfig
    from wildwalk.replay.store import EpisodeStore

    config = RunConfig.load(run_dir / "config.json")
    if checkpoint is None:
        store, paths = EpisodeStore(run_dir / "episodes"), last_episodes(run_dir, env_steps, episodes)
    else:
        store, paths = EpisodeStore(run_dir / "eval_episodes"), eval_episodes(run_dir, checkpoint, episodes)
    loaded = [e for e in (store.load(path) for path in paths) if e is not None and len(e)]
    rewards = [paid_as_now(e, config) for e in loaded]
    return probe_episodes(loaded, rewards, config.dmpo.discount, tuple(config.dmpo.critic_hidden),
                          sgd_steps=sgd_steps, seed=seed)


def probe_episodes(episodes: list, rewards: list, gamma: float, hidden: tuple, extras: tuple[str, ...] = (),
                   sgd_steps: int = 6000, seed: int = 0, margin: int = 300) -> dict:
    """The probe itself, on given episodes (their observations, plus the per-step ``extras`` named) and the rewards
    to score them by: 4/5 of the episodes to fit on, the rest held out. A cut-off episode's last ``margin`` steps
    are left out (the unknown tail of their return: γ^300 < 0.05)."""
    import flax.linen as nn
    import jax
    import jax.numpy as jnp
    import optax

    from wildwalk.agents.dmpo.networks import LayerNormMLP

    parts = []
    for i, (e, r) in enumerate(zip(episodes, rewards)):
        n, fell = len(e), bool(e.discounts[-1] == 0)
        keep = np.arange(n) if fell else np.arange(max(0, n - margin))
        if not len(keep):
            continue
        g = returns_to_go(r, e.discounts, gamma)
        x = np.concatenate([np.asarray(v[:-1]).reshape(n, -1) for _, v in sorted(e.observations.items())]
                           + [np.asarray(e.extras[k]).reshape(n, -1) for k in extras], axis=1)
        parts.append((x[keep], np.asarray(e.actions)[keep], g[keep], (n - 1 - np.arange(n))[keep],
                      np.full(len(keep), fell), np.full(len(keep), i)))
    if len(parts) < 5:
        raise SystemExit(f"error: the probe needs at least 5 usable episodes (falls, or cut-offs longer than {margin} "
                         f"steps); there are {len(parts)}")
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
    opt_state = opt.init(params)

    @jax.jit
    def step(params, opt_state, xb, ab, gb):
        grad = jax.grad(lambda p: jnp.mean((model.apply(p, xb, ab) - gb) ** 2))(params)
        updates, opt_state = opt.update(grad, opt_state)
        return optax.apply_updates(params, updates), opt_state

    train = np.flatnonzero(~held_out)
    for _ in range(sgd_steps):
        b = rng.choice(train, 256)
        params, opt_state = step(params, opt_state, x[b], a[b], g[b])
    pred, gt = np.asarray(jax.jit(model.apply)(params, x[held_out], a[held_out])), g[held_out]
    return {"extras": list(extras), "inputs": int(x.shape[1]), "episodes": int(len(ids)), "steps": int(len(g)),
            "held_out_steps": int(held_out.sum()), "sgd_steps": sgd_steps,
            "r2_held_out": float(1 - np.mean((pred - gt) ** 2) / np.var(gt)),
            "by_steps_before_fall": _by_fall_bins(pred, gt, left[held_out], fell[held_out])}


def paid_as_now(episode, config) -> np.ndarray:
    """The rewards the run's task pays now (as the learner relabels a resumed episode; see InlineRunner)."""
    from wildwalk.task.relabel import rewards_paid_now

    rewards = rewards_paid_now(episode.extras, len(episode), config.task) if config.train.env == "op3-court" else None
    return np.asarray(episode.rewards if rewards is None else rewards, dtype=np.float64)


def plot(result: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    q, g, left, fell = result["_points"]
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.2))
    ax1.scatter(g[~fell], q[~fell], s=3, alpha=0.4, label="episodes cut off by the time limit")
    ax1.scatter(g[fell], q[fell], s=3, alpha=0.4, color="C3", label="episodes that end in a fall")
    lo, hi = float(min(q.min(), g.min())), float(max(q.max(), g.max()))
    ax1.plot([lo, hi], [lo, hi], "k--", lw=1)
    ax1.set_xlabel("discounted return that followed, G_t")
    ax1.set_ylabel("critic Q(o_t, a_t)")
    ax1.legend(fontsize=8)
    if fell.any():
        order = np.argsort(left[fell])
        ax2.plot(left[fell][order], (q - g)[fell][order], ".", ms=2, alpha=0.4, color="C3")
        ax2.axhline(0, color="k", lw=1)
        ax2.set_xscale("symlog", linthresh=10)
        ax2.set_xlim(left=0)
        ax2.set_xlabel("steps left before the fall")
        ax2.set_ylabel("Q − G")
    fig.suptitle(f"{result['run_dir']} @ {result['env_steps']:,} env steps: mean Q − G {result['bias_all']:+.1f} "
                 f"(fall episodes {result['bias_fell'] if result['bias_fell'] is None else round(result['bias_fell'], 1)})")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--run-dir", type=Path, required=True)
    p.add_argument("--checkpoint", default=None, help="a file of RUN/checkpoints (default: the newest)")
    p.add_argument("--episodes", type=int, default=40, help="the last N training episodes before the checkpoint")
    p.add_argument("--source", choices=("training", "eval"), default="training",
                   help="the training episodes before the checkpoint, or its own wildwalk eval episodes (mean action)")
    p.add_argument("--probe-episodes", type=int, default=0, metavar="N",
                   help="also fit a fresh regressor to the returns of the last N episodes of --source (0: no probe)")
    p.add_argument("--out", type=Path, required=True, help="PREFIX: writes PREFIX.json and PREFIX.png")
    args = p.parse_args(argv)
    if args.episodes < 1 or args.probe_episodes < 0:
        p.error(f"--episodes {args.episodes} / --probe-episodes {args.probe_episodes}: at least 1 / 0")
    if not (args.run_dir / "config.json").exists():
        p.error(f"{args.run_dir} is not a run directory (no config.json)")
    result = calibrate(args.run_dir, args.checkpoint, args.episodes, args.source)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    plot(result, args.out.with_suffix(".png"))
    result.pop("_points")
    if args.probe_episodes:
        result["probe"] = probe(args.run_dir, result["env_steps"], args.probe_episodes,
                                checkpoint=result["checkpoint"] if args.source == "eval" else None)
    result["command"] = " ".join(["python", "benchmarks/critic_calibration.py", *argv])
    args.out.with_suffix(".json").write_text(json.dumps(result, indent=2) + "\n")
    print(f"{result['checkpoint']} ({result['env_steps']:,} env steps), {result['episodes']} episodes "
          f"({result['episodes_fell']} fell), {result['steps']:,} steps: mean Q {result['q_mean']:.1f}, "
          f"mean G {result['g_mean']:.1f}, Q − G {result['bias_all']:+.1f}")
    for name, b in result["by_steps_before_fall"].items():
        print(f"  {name:>8} steps before a fall ({b['steps']:,} steps): Q {b['q_mean']:.1f}, G {b['g_mean']:.1f}, "
              f"Q − G {b['bias']:+.1f}")
    if "probe" in result:
        pr = result["probe"]
        print(f"probe: a fresh regressor fitted to G on {pr['episodes']} episodes: held-out R² {pr['r2_held_out']:.2f}")
        for name, b in pr["by_steps_before_fall"].items():
            print(f"  {name:>8} steps before a fall ({b['steps']:,} held-out steps): predicted {b['q_mean']:.1f}, "
                  f"G {b['g_mean']:.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
