"""``wildwalk eval``: run a trained policy's mean action for a few episodes and report design.md's metrics.

The policy is the newest checkpoint's, or a run's exported ``policy.msgpack`` (``wildwalk export``; the shipped
``--pretrained`` ones). Episodes are stored under ``RUN/eval_episodes/`` (nothing collected is
lost, and training never replays them) and the summary is saved as ``RUN/eval/<context>-<time>.json``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from wildwalk.commands.policy_source import add_policy_source, resolve_policy_source
from wildwalk.errors import WildwalkError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_policy_source(parser, "evaluate")
    parser.add_argument("--context", default=None,
                        help="evaluation context of the OP3 court: nominal | extra-wall | black-floor | robot3 | "
             "wall-reaction | wall-reaction-open (default: the run's training context)")
    parser.add_argument("--episodes", type=int, default=3, help="evaluation episodes (default: 3)")
    parser.add_argument("--seed", type=int, default=12345, help="seed of the evaluation env (default: 12345)")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    # wildwalk.eval (issue 8): Table 2 over every evaluation context
    parser.add_argument("--all-contexts", action="store_true",
                        help="evaluate in every context (wildwalk.eval.contexts) and write Table 2 as "
                             "RUN/eval/table2.md and RUN/eval/table2.json")


def evaluate(run_dir: Path, context: str | None, episodes: int, seed: int) -> dict:
    from wildwalk.actor import Actor
    from wildwalk.config import RunConfig
    from wildwalk.replay import EpisodeStore
    from wildwalk.training.evaluation import summarize
    from wildwalk.training.policy_file import load_latest_policy

    if episodes < 1:
        raise WildwalkError(f"--episodes must be >= 1, got {episodes}")
    config_path = run_dir / "config.json"
    if not config_path.exists():
        raise WildwalkError(f"{config_path} does not exist (is {run_dir} a run directory?)")
    config = RunConfig.load(config_path)
    # wildwalk.eval (issue 8): the context's env (incl. the fixed-start wall-reaction test), recording true paths
    from wildwalk.eval.contexts import make_eval_env, nominal_turn_rate, turning_side

    side = turning_side(nominal_turn_rate(run_dir))
    env, start = make_eval_env(config, context, seed, side)
    policy, counters, ckpt_path = load_latest_policy(run_dir, config, env)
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
    from wildwalk.eval.metrics import add_trajectories  # wildwalk.eval (issue 8): distance, wall contacts, paths

    add_trajectories(summary, env, config, start, side, out_dir / f"{stem}.trajectories.json")
    (out_dir / f"{stem}.json").write_text(
        json.dumps(summary, indent=2, sort_keys=True) + "\n")
    return summary


def run(args: argparse.Namespace) -> int:
    resolve_policy_source(args)
    if args.all_contexts:  # wildwalk.eval (issue 8)
        from wildwalk.eval.table import run_all_contexts

        return run_all_contexts(args.run_dir, args.episodes, args.seed, as_json=args.json)
    summary = evaluate(args.run_dir, args.context, args.episodes, args.seed)
    if args.json:
        print(json.dumps(summary, sort_keys=True))
        return 0
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"{args.run_dir} — {summary['checkpoint']}, context {summary['context']}")
    table.add_column("metric")
    table.add_column("value", justify="right")
    for key, value in summary.items():
        table.add_row(key, f"{value:.4g}" if isinstance(value, float) else str(value))
    Console().print(table)
    return 0
