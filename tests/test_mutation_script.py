"""scripts/mutation.py's watchdog: a mutmut run that stops making progress is killed (its whole process group)
and reported as stalled, so that the script can resume it; one that keeps writing, or exits, is left alone."""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

from tests.script_loader import load_script


def _script():
    return load_script("scripts/mutation.py", "wildwalk_mutation_script")


def test_a_silent_run_is_killed_with_its_children_and_a_busy_or_finished_one_is_not(tmp_path):
    m = _script()
    (tmp_path / "died").mkdir()
    env = dict(os.environ)
    # silent: a parent and a child that sleep without writing anything; the child's pid is left in a file
    silent = [sys.executable, "-c", "import subprocess, sys, time; p = subprocess.Popen([sys.executable, '-c', "
              "'import time; time.sleep(60)']); open('child.pid', 'w').write(str(p.pid)); time.sleep(60)"]
    start = time.monotonic()
    assert m._run_until_stalled(silent, tmp_path, env, stall_s=2.0, poll_s=0.1) is False
    assert time.monotonic() - start < 10
    child = int((tmp_path / "child.pid").read_text())
    time.sleep(0.2)
    assert not Path(f"/proc/{child}").exists() or "Z" in Path(f"/proc/{child}/stat").read_text().split()[2]
    # busy: prints every 0.1 s for 1.5 s, longer than the stall limit, then exits
    busy = [sys.executable, "-c", "import time\nfor _ in range(15):\n    print('.', flush=True); time.sleep(0.1)"]
    assert m._run_until_stalled(busy, tmp_path, env, stall_s=0.6, poll_s=0.1) is True
    assert m._run_until_stalled([sys.executable, "-c", "pass"], tmp_path, env, stall_s=0.6, poll_s=0.1) is True
    # a run whose worker died: mutmut prints the traceback and then waits forever; restarted at once
    died = [sys.executable, "-c", "import sys, time; print('Traceback (most recent call last):', flush=True); "
            "time.sleep(60)"]
    start = time.monotonic()
    assert m._run_until_stalled(died, tmp_path / "died", env, stall_s=30.0, poll_s=0.1) is False
    assert time.monotonic() - start < 10
