"""Mutation score of the modules where a silent bug costs robot-days: ``make mutation`` (not part of CI).

Each module is mutated by mutmut (one small change at a time: an operator, a constant, a comparison, a sign) and
that module's own fast tests are run against every mutant; a mutant the tests do not fail "survives". The score
is detected / all, where detected counts mutmut's "killed", its "suspicious" (the tests failed, but slowly: on a
busy machine that says nothing about the mutant) and its "timeout" (the mutant made the tests hang, which CI's
time limit reports as surely as a failure); the counts of each are kept in the table. Mutants that survive are either killed by a new test or
explained in docs/mutation.md ("Equivalent survivors") as changes no behaviour can tell apart.

mutmut rewrites the files it mutates in place, so every module is measured in a throw-away copy of the repository
(tracked files only), with this checkout's interpreter and that copy first on PYTHONPATH: the working tree is never
touched. It is niced and runs one module at a time, because the machines it runs on are small and often busy.

    python scripts/mutation.py                       # every module below, then rewrite docs/mutation.md's table
    python scripts/mutation.py wildwalk/task/reward.py   # only these (the table keeps the other rows)
"""

from __future__ import annotations

import argparse
import datetime
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DOC = ROOT / "docs" / "mutation.md"
BEGIN, END = "<!-- mutation-scores: begin (written by scripts/mutation.py) -->", "<!-- mutation-scores: end -->"

# module -> its fast tests (seconds per mutant, not minutes).
MODULES: dict[str, list[str]] = {
    "wildwalk/task/reward.py": ["tests/task/test_task_reward.py", "tests/task/test_task_paid_speed.py"],
    "wildwalk/task/velocity.py": ["tests/task/test_task_velocity_guards.py", "tests/task/test_task_velocity_gate.py",
                                  "tests/task/test_task_velocity.py"],  # fastest first: -x stops at a kill
    "wildwalk/task/termination.py": ["tests/task/test_task_termination.py"],
    "wildwalk/task/actions.py": ["tests/task/test_task_actions.py"],
    "wildwalk/robot/joint_limits.py": ["tests/robot/test_joint_limits.py", "tests/task/test_task_actions.py"],
    "wildwalk/task/standup.py": ["tests/task/test_task_standup.py", "tests/task/test_task_standup_decisions.py"],
    "wildwalk/agents/dmpo/losses.py": ["tests/agents/test_dmpo_losses_edges.py", "tests/agents/test_dmpo_losses.py",
                                       "tests/agents/test_dmpo_mstep_std_fit.py"],  # its slowest test last
    "wildwalk/replay/buffer.py": ["tests/replay/test_replay_buffer.py", "tests/replay/test_replay_buffer_capacity.py"],
    "wildwalk/replay/rate_limiter.py": ["tests/replay/test_rate_limiter.py"],
    "wildwalk/distributed/validation.py": ["tests/distributed/test_episode_validation.py"],
    "wildwalk/robot/safety.py": ["tests/ros/test_safety_layer.py", "tests/robot/test_safety_layer_limits.py"],
}

STATUSES = ("killed", "survived", "timeout", "suspicious", "skipped")


def copy_repo(dest: Path) -> None:
    """The tracked and untracked-but-not-ignored files of this checkout (no .venv, runs, caches)."""
    files = subprocess.run(["git", "ls-files", "-co", "--exclude-standard", "-z"], cwd=ROOT, check=True,
                           capture_output=True).stdout.decode().split("\0")
    for name in filter(None, files):
        src = ROOT / name
        if src.is_file():
            (dest / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / name)


def _run_until_stalled(cmd: list[str], cwd: Path, env: dict, stall_s: float, poll_s: float = 5.0) -> bool:
    """Run ``cmd``; True when it exits, False when neither its output nor mutmut's cache changed for ``stall_s``
    seconds, or when it printed a traceback (mutmut's worker died and the run waits for it forever); then its whole
    process group has been killed."""
    log, cache = cwd / "mutmut.log", cwd / ".mutmut-cache"
    start = log.stat().st_size if log.exists() else 0
    with open(log, "ab") as out:
        proc = subprocess.Popen(cmd, cwd=cwd, env=env, stdout=out, stderr=subprocess.STDOUT, start_new_session=True)
    last, seen = time.monotonic(), None
    try:
        while proc.poll() is None:
            time.sleep(poll_s)
            stamp = tuple(p.stat().st_mtime_ns if p.exists() else 0 for p in (log, cache)) + (log.stat().st_size,)
            if stamp != seen:
                seen, last = stamp, time.monotonic()
                with open(log, "rb") as f:
                    f.seek(start)
                    if b"Traceback (most recent call last)" in f.read():
                        return False
            elif time.monotonic() - last > stall_s:
                return False
        return True
    finally:  # stalled, or this script interrupted: its own session would outlive it otherwise
        for sig in (signal.SIGTERM, signal.SIGKILL):
            if proc.poll() is not None:
                break
            try:
                os.killpg(proc.pid, sig)
                proc.wait(timeout=30)
            except (ProcessLookupError, subprocess.TimeoutExpired):
                continue


def measure(module: str, tests: list[str], nice: int, stall_s: float = 600.0, restarts: int = 3) -> dict:
    """Run mutmut on ``module`` in a fresh copy; return counts per status and the survivors' diffs."""
    work = Path(tempfile.mkdtemp(prefix="wildwalk-mutation-"))
    try:
        copy_repo(work)
        env = dict(os.environ, PYTHONPATH=str(work), PYTHONDONTWRITEBYTECODE="1",
                   # JAX's compilation cache, shared by the mutants' runs: a mutant recompiles only what it changed
                   # (the key is the computation itself), which halves the CPU time of a JAX module's tests.
                   JAX_COMPILATION_CACHE_DIR=str(work / ".jax-cache"), JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS="0",
                   JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES="-1")
        # mutmut 2 counts only exit status 1 as a kill; a mutant that breaks the import (pytest's 2) is killed too.
        pytest = f"{sys.executable} -m pytest -x -q -p no:cacheprovider -o addopts= " + " ".join(tests)
        # A mutant that makes the tests hang: mutmut's own time limit (10 × its baseline) kills only the shell it
        # started, and then waits for the hung pytest forever (it holds the output pipe). ``timeout`` kills pytest
        # itself at a limit of the same size, measured here on the unmutated copy; exit 124 → 1, a kill.
        start = time.monotonic()
        subprocess.run(["nice", "-n", str(nice), *pytest.split()], cwd=work, env=env, stdout=subprocess.DEVNULL,
                       stderr=subprocess.DEVNULL, check=False)
        limit = 10 * (time.monotonic() - start) + 60
        runner = f"sh -c 'timeout -k 10 {limit:.0f} {pytest} || exit 1'"
        mutmut = [sys.executable, "-m", "mutmut"]
        run = ["nice", "-n", str(nice), *mutmut, "run", "--paths-to-mutate", module, "--runner", runner,
               "--tests-dir", "tests", "--no-progress", "--simple-output"]
        for attempt in range(1 + restarts):
            if _run_until_stalled(run, work, env, stall_s):
                break
            if attempt == restarts:
                print(f"{module}: mutmut stalled {restarts + 1} times; the counts below are partial",
                      file=sys.stderr, flush=True)
                break
            # mutmut 2.5.1's worker process sometimes dies ("Attribute Mutant.line is required": its cache read
            # racing a write; seen each time ``mutmut results`` was run in the copy during a run, so watch the
            # cache's mtime instead) and the run then waits forever: kill it, put the module back as it was (it
            # may have been left mutated) and resume from mutmut's cache.
            shutil.copy2(ROOT / module, work / module)
            print(f"{module}: mutmut stalled (a traceback, or no progress for {stall_s:.0f} s), restarted "
                  f"({attempt + 1} of {restarts})",
                  file=sys.stderr, flush=True)
        counts, survivors = {}, []
        for status in STATUSES:
            out = subprocess.run([*mutmut, "result-ids", status], cwd=work, env=env, capture_output=True, text=True)
            ids = [int(x) for x in re.findall(r"\d+", out.stdout)] if out.returncode == 0 else []
            counts[status] = len(ids)
            if status in ("survived", "timeout", "suspicious"):
                for i in ids:
                    diff = subprocess.run([*mutmut, "show", str(i)], cwd=work, env=env, capture_output=True,
                                          text=True).stdout
                    survivors.append((status, i, _short_diff(diff)))
        return {"counts": counts, "survivors": survivors}
    finally:
        shutil.rmtree(work, ignore_errors=True)


def _short_diff(diff: str) -> str:
    lines = [ln for ln in diff.splitlines() if ln.startswith(("-", "+")) and not ln.startswith(("---", "+++"))]
    return " / ".join(ln.strip() for ln in lines)


def score(counts: dict) -> float | None:
    total = sum(counts[s] for s in ("killed", "survived", "timeout", "suspicious"))
    return None if total == 0 else (counts["killed"] + counts["suspicious"] + counts["timeout"]) / total


def rescore_doc() -> None:
    """Recompute every row's score from the counts it records (after a change to :func:`score`)."""
    text = DOC.read_text()
    head, rest = text.split(BEGIN, 1)
    old, tail = rest.split(END, 1)

    def row(m: re.Match) -> str:
        module, killed, survived, timeout, suspicious, date = m.groups()
        c = {"killed": int(killed), "survived": int(survived), "timeout": int(timeout), "suspicious": int(suspicious)}
        s = score(c)
        shown = "n/a" if s is None else f"{100 * s:.1f} %"
        return f"| `{module}` | {shown} | {killed} | {survived} | {timeout} | {suspicious} | {date} |"

    new = re.sub(r"^\| `([^`]+)` \| [^|]+ \| (\d+) \| (\d+) \| (\d+) \| (\d+) \| ([^|]+) \|$", row, old, flags=re.M)
    DOC.write_text(head + BEGIN + new + END + tail)


def write_doc(results: dict[str, dict]) -> None:
    """Rewrite the generated section of docs/mutation.md; rows of modules not measured this time are kept."""
    text = DOC.read_text() if DOC.exists() else f"# Mutation testing\n\n{BEGIN}\n{END}\n"
    head, rest = text.split(BEGIN, 1)
    old, tail = rest.split(END, 1)
    rows = {m.group(1): m.group(0) for m in re.finditer(r"^\| `([^`]+)` \|.*$", old, re.M)}
    old_survivors = dict(re.findall(r"^### `([^`]+)`\n((?:- .*\n)*)", old, re.M))
    today = datetime.date.today().isoformat()
    for module, r in results.items():
        c = r["counts"]
        s = score(c)
        shown = "n/a" if s is None else f"{100 * s:.1f} %"
        rows[module] = (f"| `{module}` | {shown} | {c['killed']} | {c['survived']} | {c['timeout']} | "
                        f"{c['suspicious']} | {today} |")
        old_survivors[module] = "".join(f"- {st} #{i}: `{d}`\n" for st, i, d in r["survivors"])
    table = ["| module | score | killed | survived | timeout | suspicious | measured |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    table += [rows.get(m, f"| `{m}` | not measured | | | | | |") for m in MODULES]
    surv = ["", "Survivors as mutmut shows them (removed line / added line):", ""]
    for m in MODULES:
        if old_survivors.get(m):
            surv += [f"### `{m}`", old_survivors[m].rstrip("\n"), ""]
    DOC.write_text(head + BEGIN + "\n" + "\n".join(table + surv) + "\n" + END + tail)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("modules", nargs="*", help="modules to measure (default: all)")
    p.add_argument("--nice", type=int, default=15, help="niceness of the mutmut runs (default 15)")
    p.add_argument("--stall-minutes", type=float, default=10.0,
                   help="restart mutmut (resuming from its cache) when it makes no progress this long (default 10)")
    p.add_argument("--rescore", action="store_true", help="only recompute the table's scores from its counts")
    args = p.parse_args(argv)
    # SIGTERM (kill, a CI time limit) unwinds like Ctrl-C: mutmut's process group is killed and the copy removed.
    signal.signal(signal.SIGTERM, lambda signum, frame: sys.exit(128 + signum))
    if args.rescore:
        rescore_doc()
        return 0
    unknown = [m for m in args.modules if m not in MODULES]
    if unknown:
        p.error(f"not a measured module: {', '.join(unknown)} (known: {', '.join(MODULES)})")
    results = {}
    for module in args.modules or list(MODULES):
        r = measure(module, MODULES[module], args.nice, stall_s=60.0 * args.stall_minutes)
        results[module] = r
        s = score(r["counts"])
        print(f"{module}: {'n/a' if s is None else f'{100 * s:.1f} %'} {r['counts']}", flush=True)
        write_doc({module: r})  # after each module: an interrupted run keeps what it measured
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
