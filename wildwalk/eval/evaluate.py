"""Evaluating a run's trained policy: its mean action for a few episodes in one evaluation context, summarised
under the eval JSON keys (:func:`wildwalk.training.evaluation.summarize`) and saved in the run directory.

The policy is the newest checkpoint's, or a run's exported ``policy.msgpack`` (``wildwalk export``; the shipped
``--pretrained`` ones). Episodes are stored under ``RUN/eval_episodes/`` (nothing collected is lost, and training
never replays them) and the summary is saved as ``RUN/eval/<context>-<time>.json``, beside the true paths
(``<context>-<time>.trajectories.json``) that Table 2 and the trajectory figures are built from.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import gymnasium

from wildwalk.builders import build_env, load_policy
from wildwalk.config import RunConfig
from wildwalk.envs import OP3_COURT
from wildwalk.errors import WildwalkError
from wildwalk.eval.contexts import eval_setup, nominal_turn_rate, turning_side
from wildwalk.eval.metrics import TrajectoryRecorder, add_trajectories


def make_eval_env(config: RunConfig, name: str | None, seed: int, side: str = "right"
                  ) -> tuple[gymnasium.Env, tuple[float, float, float] | None]:
    """The run's env under evaluation context ``name`` (None: the run's training context), wrapped in a
    :class:`~wildwalk.eval.metrics.TrajectoryRecorder` on the OP3 court; returns (env, start pose or None)."""
    if config.train.env != OP3_COURT:
        return build_env(config, seed=seed, context=name), None
    config, context, start = eval_setup(config, name, side)
    return TrajectoryRecorder(build_env(config, seed=seed, context=context.sim_context)), start


def load_run_config(run_dir: Path) -> RunConfig:
    """``RUN/config.json``, or a clear error when ``run_dir`` is not a run directory."""
    config_path = Path(run_dir) / "config.json"
    if not config_path.exists():
        raise WildwalkError(f"{config_path} does not exist (is {run_dir} a run directory?)")
    return RunConfig.load(config_path)


def evaluate(run_dir: Path, context: str | None, episodes: int, seed: int, checkpoint: str | None = None) -> dict:
    """Evaluate the run's latest policy (or that of ``checkpoint``, a file of its checkpoints/) in ``context``
    (None: its training context); returns the saved summary."""
    from wildwalk.actor import Actor
    from wildwalk.replay import EpisodeStore
    from wildwalk.training.evaluation import summarize

    if episodes < 1:
        raise WildwalkError(f"--episodes must be >= 1, got {episodes}")
    run_dir = Path(run_dir)
    config = load_run_config(run_dir)
    # The wall-reaction test puts the wall on the side the policy turns to (from its nominal evaluation).
    side = turning_side(nominal_turn_rate(run_dir))
    env, start = make_eval_env(config, context, seed, side)
    policy, counters, ckpt_path = load_policy(run_dir, config, env, checkpoint)
    actor = Actor(env, policy, None, actor_id="eval", seed=seed,
                  location=config.train.location or getattr(env.unwrapped, "location", None))
    store = EpisodeStore(run_dir / "eval_episodes", compress=config.replay.compress_episodes)
    collected = []
    for _ in range(episodes):
        episode = actor.run_episode(deterministic=True)
        episode.info.update(eval=True, context=context, checkpoint=ckpt_path.name)
        store.write(episode)
        collected.append(episode)
    env.close()
    summary = summarize(collected)
    summary.update(
        context=context or config.train.context or getattr(env.unwrapped, "context", None),
        checkpoint=ckpt_path.name,
        env_steps=counters.get("env_steps"),
        sgd_steps=counters.get("sgd_steps"),
    )
    out_dir = run_dir / "eval"
    out_dir.mkdir(exist_ok=True)
    stem = f"{summary['context'] or 'default'}-{time.strftime('%Y%m%d-%H%M%S')}"
    add_trajectories(summary, env, config, start, side, out_dir / f"{stem}.trajectories.json")
    (out_dir / f"{stem}.json").write_text(json.dumps(summary, indent=2, sort_keys=True) + "\n")
    return summary
