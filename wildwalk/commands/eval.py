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
             "wall-reaction | wall-reaction-open (default: the run's training context). A named context is "
             "evaluated on that context's robot, without the run's calibrated simulator settings (kp_scale ... "
             "joint_offsets); the default evaluates in the run's own training simulator, calibration included")
    parser.add_argument("--episodes", type=int, default=3, help="evaluation episodes (default: 3)")
    parser.add_argument("--seed", type=int, default=12345, help="seed of the evaluation env (default: 12345)")
    parser.add_argument("--checkpoint", default=None, metavar="FILE",
                        help="evaluate this checkpoint of the run (a file name in RUN/checkpoints/) instead of the "
                             "newest: to pick a run's best policy by evaluation")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    parser.add_argument("--all-contexts", action="store_true",
                        help="evaluate in every context (wildwalk.eval.contexts) and write Table 2 as "
                             "RUN/eval/table2.md and RUN/eval/table2.json")


def run(args: argparse.Namespace) -> int:
    resolve_policy_source(args)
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
