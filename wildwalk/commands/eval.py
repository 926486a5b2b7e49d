"""``wildwalk eval``: run a trained policy's mean action for a few episodes and print the eval metrics
(:mod:`wildwalk.eval.evaluate` does the work: which policy, where episodes and summaries are saved).
"""

from __future__ import annotations

import argparse
import json

from wildwalk.commands.policy_source import add_policy_source, resolve_policy_source


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_policy_source(parser, "evaluate")
    parser.add_argument("--context", default=None,
                        help="evaluation context of the OP3 court: nominal | extra-wall | black-floor | robot3 | "
             "wall-reaction | wall-reaction-open | open (default: the run's training context). A named context is "
             "evaluated on that context's robot, without the run's calibrated simulator settings (kp_scale ... "
             "joint_offsets); the default evaluates in the run's own training simulator, calibration included")
    parser.add_argument("--episodes", type=int, default=3, help="evaluation episodes (default: 3)")
    parser.add_argument("--seed", type=int, default=12345, help="seed of the evaluation env (default: 12345)")
    parser.add_argument("--checkpoint", default=None, metavar="FILE",
                        help="evaluate this checkpoint of the run (a file name in RUN/checkpoints/) instead of the "
                             "newest: to pick a run's best policy by evaluation")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    parser.add_argument("--select", action="store_true",
                        help="evaluate the run's checkpoints (every kept one, or the first past each multiple of "
                             "--every env steps) and mark the best: the fastest at most --max-falls-per-min; each "
                             "checkpoint is evaluated once per context, episodes and seed (RUN/checkpoint_evals.json). "
                             "Export it with `wildwalk export --checkpoint FILE`")
    parser.add_argument("--every", type=int, default=0, metavar="STEPS",
                        help="with --select: only the first checkpoint past each multiple of STEPS env steps")
    parser.add_argument("--max-falls-per-min", type=float, default=None, metavar="F",
                        help="with --select: the most falls per minute the best may have (default: 1)")
    parser.add_argument("--all-contexts", action="store_true",
                        help="evaluate in every context (wildwalk.eval.contexts) and write Table 2 as "
                             "RUN/eval/table2.md and RUN/eval/table2.json")


def run(args: argparse.Namespace) -> int:
    resolve_policy_source(args)
    if args.select:
        return _select(args)
    if args.all_contexts:
        from wildwalk.eval.table import evaluate_all_contexts, to_markdown

        table = evaluate_all_contexts(args.run_dir, args.episodes, args.seed)
        print(json.dumps(table, sort_keys=True) if args.json else to_markdown(table), end="\n" if args.json else "")
        return 0
    from wildwalk.eval.evaluate import evaluate

    summary = evaluate(args.run_dir, args.context, args.episodes, args.seed, args.checkpoint)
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


def _select(args: argparse.Namespace) -> int:
    from wildwalk.errors import WildwalkError
    from wildwalk.eval.selection import MAX_FALLS_PER_MIN, NOMINAL, best_checkpoint, evaluate_checkpoints

    if args.checkpoint is not None or args.all_contexts:
        raise WildwalkError("--select evaluates the run's checkpoints itself: drop --checkpoint / --all-contexts")
    if args.every < 0:
        raise WildwalkError(f"--every must be >= 0 env steps, got {args.every}")
    bound = MAX_FALLS_PER_MIN if args.max_falls_per_min is None else args.max_falls_per_min
    context = args.context or NOMINAL

    def progress(name: str, row: dict) -> None:
        if not args.json:
            print(f"{name}: {row['env_steps']:,} env steps, {row.get('forward_speed_mean') or 0:.3f} m/s, "
                  f"{row.get('falls_per_min') or 0:.2f} falls/min", flush=True)

    rows = evaluate_checkpoints(args.run_dir, args.episodes, args.seed, args.every, context, on_result=progress)
    if not rows:
        raise WildwalkError(f"{args.run_dir / 'checkpoints'} holds no checkpoint to evaluate")
    best = best_checkpoint(rows, bound)
    if args.json:
        print(json.dumps({"context": context, "episodes": args.episodes, "seed": args.seed, "every": args.every,
                          "max_falls_per_min": bound, "checkpoints": rows, "best": best}, sort_keys=True))
        return 0
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"{args.run_dir}: {len(rows)} checkpoints, {args.episodes} episodes each, {context}, "
                        f"seed {args.seed}")
    table.add_column("checkpoint", no_wrap=True, min_width=23)  # the name to pass on: never cut
    for column in ("env steps", "m/s", "falls/min", "falls at a wall", "length", ""):
        table.add_column(column, justify="right")
    for r in rows:
        at_wall = r.get("falls_at_wall")  # absent from evaluations cached before it was counted
        at_wall = "–" if at_wall is None else f"{at_wall}/{r.get('falls') or 0}"
        table.add_row(r["checkpoint"], f"{r['env_steps'] or 0:,}", f"{r.get('forward_speed_mean') or 0:.3f}",
                      f"{r.get('falls_per_min') or 0:.2f}", at_wall, f"{r.get('episode_length_mean') or 0:.0f}",
                      "best" if best is not None and r["checkpoint"] == best["checkpoint"] else "")
    console = Console()
    console.print(table)
    console.print(f"best (fastest at <= {bound:g} falls/min): "
                  + (f"{best['checkpoint']} — export it with `wildwalk export --run-dir {args.run_dir} "
                     f"--checkpoint {best['checkpoint']} --out DIR`" if best else "none"))
    return 0
