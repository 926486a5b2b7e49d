#!/usr/bin/env python
"""Redraw the learning figures in docs/ from the run directories they were made from: one command for all.

Every ``docs/*.json`` that ``benchmarks/learn_to_walk.py``, ``benchmarks/paired_branches.py``,
``benchmarks/critic_calibration.py`` or ``benchmarks/fall_precursors.py`` wrote records the command that made it. This runs each of those commands again
so that nothing trains — learn_to_walk with ``--report-only``, paired_branches without ``--make`` (and its
``--steps``/``--parallel``) — with ``--out docs/<name>``; evaluations already cached are not repeated, so the JSON
and the PNG beside it are rewritten from the runs as they are now. Runs live
outside the repository (they are gigabytes); a figure whose run directory is not on this machine is left as it is
and listed, with the directory it needs — the training commands are next to each figure in docs/learning.md.

    python scripts/redraw_docs.py                   # every figure whose runs are here
    python scripts/redraw_docs.py --runs /work/runs # run directories recorded as runs/X are looked up as /work/runs/X
    python scripts/redraw_docs.py --dry-run         # say what would be redrawn, run nothing
"""

from __future__ import annotations

import argparse
import json
import shlex
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = "benchmarks/learn_to_walk.py"
# script -> (the option naming the run directory or folder of runs, options dropped with their value, flag added)
SCRIPTS = {
    SCRIPT: ("--run-dir", (), "--report-only"),
    "benchmarks/paired_branches.py": ("--root", ("--make", "--steps", "--parallel"), None),
    "benchmarks/critic_calibration.py": ("--run-dir", (), None),
    "benchmarks/fall_precursors.py": ("--run-dir", (), None),  # rolls its episodes again: seeded, the same ones
}


def redraw_command(recorded: str, out: Path, runs: Path | None) -> tuple[list[str], Path]:
    """The recorded command as one that trains nothing and writes to ``out`` (a prefix), and its run directory
    (for paired_branches: its folder of branches).

    A trailing comment in parentheses is dropped; an ``--out`` of the original is replaced; a relative run dir
    ``runs/X`` becomes ``RUNS/X`` when ``runs`` is given."""
    text = recorded.split("  (")[0].strip()
    words = shlex.split(text)
    if len(words) < 2 or words[1] not in SCRIPTS:
        raise ValueError(f"not a command of {', '.join(SCRIPTS)}: {recorded!r}")
    script = words[1]
    run_option, dropped, added = SCRIPTS[script]
    args, extra = (words[2:], []) if "--" not in words else (words[2:words.index("--")], words[words.index("--"):])
    cleaned, i = [], 0
    while i < len(args):
        if args[i] in ("--out", *dropped):
            i += 2
            continue
        cleaned.append(args[i])
        i += 1
    if run_option not in cleaned:
        raise ValueError(f"no {run_option} in {recorded!r}")
    k = cleaned.index(run_option) + 1
    run_dir = Path(cleaned[k])
    if runs is not None and not run_dir.is_absolute() and run_dir.parts[:1] == ("runs",):
        run_dir = runs.joinpath(*run_dir.parts[1:])
    cleaned[k] = str(run_dir)
    if added is not None and added not in cleaned:
        cleaned.append(added)
    return [sys.executable, script, *cleaned, "--out", str(out), *extra], run_dir


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--docs", type=Path, default=ROOT / "docs", help="the folder of figures (default: docs/)")
    p.add_argument("--runs", type=Path, default=None, help="where run directories recorded as runs/X are")
    p.add_argument("--dry-run", action="store_true", help="list what would be redrawn; run nothing")
    args = p.parse_args(argv)
    redrawn, missing = [], []
    for path in sorted(args.docs.glob("*.json")):
        recorded = json.loads(path.read_text()).get("command")
        if not (isinstance(recorded, str) and any(script in recorded for script in SCRIPTS)):
            continue
        out = path.with_suffix("")
        out = out.relative_to(ROOT) if out.is_relative_to(ROOT) else out  # recorded in the JSON: keep it portable
        cmd, run_dir = redraw_command(recorded, out, args.runs)
        if not (run_dir if run_dir.is_absolute() else ROOT / run_dir).exists():
            missing.append((path.name, run_dir))
            continue
        print("+", shlex.join(cmd[1:]), flush=True)
        if not args.dry_run:
            subprocess.run(cmd, check=True, cwd=ROOT)
        redrawn.append(path.name)
    print(f"{'would redraw' if args.dry_run else 'redrawn'}: {len(redrawn)}" + "".join(f"\n  {n}" for n in redrawn))
    print(f"left as they are (run directory not on this machine): {len(missing)}"
          + "".join(f"\n  {n}: needs {d}" for n, d in missing))
    return 0


if __name__ == "__main__":
    sys.exit(main())
