"""``wildwalk plot``: learning curves and the learner's metrics of a run from its metrics.jsonl, as PNG files in
``RUN/plots/`` (:mod:`wildwalk.eval.curves` draws them); ``--compare`` overlays other runs' learner metrics."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--run-dir", type=Path, required=True, help="the run to plot")
    parser.add_argument("--out", type=Path, default=None, help="output folder (default: RUN/plots)")
    parser.add_argument("--smooth", type=int, default=20, help="moving-average window in episodes (default: 20)")
    parser.add_argument("--compare", type=Path, nargs="+", default=[], metavar="RUN",
                        help="other runs whose learner metrics are drawn beside this run's (OUT/learner_compare.png)")


def run(args: argparse.Namespace) -> int:
    from wildwalk.eval.curves import plot_learner, plot_run

    for path in plot_run(args.run_dir, args.out, args.smooth):
        print(path)
    if args.compare:
        out = (args.out or args.run_dir / "plots") / "learner_compare.png"
        path = plot_learner([args.run_dir, *args.compare], out, args.smooth)
        print(path if path is not None else "no learner metrics in these runs yet")
    return 0
