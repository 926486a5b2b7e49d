"""Fingerprints of what a run computes — env steps, actor actions, learner updates — to compare two code versions.

Why: two training runs of one seed differ (two actor threads and the learner interleave as the machine schedules
them), so a changed learning curve cannot tell a code change from a different draw. These fingerprints can: the same
config, seeds and inputs through the env (fixed actions), the actor (a fresh policy with the run's exploration
noise) and the learner (fixed batches) give the same hashes exactly when the code computes the same thing.

Usage (each tree's own code; the printed lines are compared)::

    python benchmarks/fingerprint.py --config experiments/blind_reset_free_mirror.json
    git archive REV | tar -x -C /tmp/old && (cd /tmp/old && PYTHONPATH=. python benchmarks/fingerprint.py \\
        --config experiments/blind_reset_free_mirror.json)

Runs in about a minute on a CPU. Written to work on older trees too (an actor without ``exploration=`` takes the
noise exponent directly, as before the exploration setting existed).
"""

from __future__ import annotations

import argparse
import hashlib
import inspect

import numpy as np


def _sha(*arrays) -> str:
    return hashlib.sha1(b"".join(np.ascontiguousarray(a, np.float32).tobytes() for a in arrays)).hexdigest()[:12]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--config", required=True, help="a run config (JSON) on the OP3 court")
    p.add_argument("--steps", type=int, default=400, help="env steps with fixed actions (default 400)")
    args = p.parse_args(argv)

    import jax

    from wildwalk.actor import Actor
    from wildwalk.builders import build_agent, build_env
    from wildwalk.config import RunConfig
    from wildwalk.types import Batch

    config = RunConfig.load(args.config)
    env = build_env(config, seed=5)
    rng = np.random.default_rng(0)
    obs, _ = env.reset(seed=11)
    observations, rewards, falls = [obs["proprio"].copy()], [], 0
    for _ in range(args.steps):
        obs, reward, terminated, truncated, _ = env.step(np.clip(rng.normal(0, 0.3, 20), -1, 1).astype(np.float32))
        observations.append(obs["proprio"].copy())
        rewards.append(reward)
        falls += int(terminated)
        if terminated or truncated:
            obs, _ = env.reset()
            observations.append(obs["proprio"].copy())
    o, r = np.array(observations), np.array(rewards)
    print(f"env: observations {_sha(o)}, rewards {_sha(r)} (sum {r.sum():.6f}), falls {falls}")

    agent = build_agent(config, env)
    brng = np.random.default_rng(1)
    idx = brng.integers(0, len(o) - 1, size=(20, config.dmpo.batch_size))
    batches = [Batch({"proprio": o[i]}, np.clip(brng.normal(0, 0.3, (len(i), 20)), -1, 1).astype(np.float32),
                     r[np.minimum(i, len(r) - 1)].astype(np.float32), np.full(len(i), 0.99, np.float32),
                     {"proprio": o[i + 1]}) for i in idx]
    agent.learner.step_many(batches[:10])
    metrics = agent.learner.step_many(batches[10:])
    leaves = jax.tree_util.tree_leaves(agent.learner.state.params)
    print(f"learner: parameters after 20 steps {_sha(*[np.asarray(x) for x in leaves])}, "
          f"critic loss {float(metrics['critic_loss']):.6f}")

    actor_env = build_env(config, seed=1000)
    kwargs = {}
    if "exploration" in inspect.signature(Actor.__init__).parameters:
        from wildwalk.builders import build_exploration

        kwargs["exploration"] = build_exploration(config)
    else:
        kwargs["noise_exponent"] = config.dmpo.exploration_noise_exponent

    class Weights:
        def get_weights(self):
            return agent.learner.get_weights()

    actor = Actor(actor_env, agent.make_policy(), Weights(), seed=1000, max_episode_steps=200, **kwargs)
    episodes = [actor.run_episode() for _ in range(2)]
    print("actor: " + ", ".join(f"{len(e)} steps {_sha(e.actions)} return {float(e.rewards.sum()):.6f}"
                                for e in episodes))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
