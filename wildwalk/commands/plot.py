"""``wildwalk plot``: learning curves of a run from its metrics.jsonl, as PNG files in ``RUN/plots/``
(:func:`wildwalk.eval.curves.plot_run` draws them)."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--run-dir", type=Path, required=True, help="the run to plot")
    parser.add_argument("--out", type=Path, default=None, help="output folder (default: RUN/plots)")
    parser.add_argument("--smooth", type=int, default=20, help="moving-average window in episodes (default: 20)")


def run(args: argparse.Namespace) -> int:
    from wildwalk.eval.curves import plot_run

    for path in plot_run(args.run_dir, args.out, args.smooth):
        print(path)
    return 0
