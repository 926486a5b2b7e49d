"""scripts/redraw_docs.py: every learning figure in docs/ redrawn from its runs by one command.

Why: a figure is only as good as the command that made it; this checks that the recorded commands are rerun as
report-only (a redraw must never train), write where the figure is, and leave a figure alone — listed — when its
runs are not on this machine.
"""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

from tests.script_loader import load_script


def load():
    return load_script("scripts/redraw_docs.py", "redraw_docs")


def test_recorded_commands_become_report_only_redraws(tmp_path):
    rd = load()
    cmd, run_dir = rd.redraw_command(
        "python benchmarks/learn_to_walk.py blind --seeds 0,1,2 --run-dir runs/rf --eval-checkpoints 10 --out x/old"
        "  (runs: see docs/learning.md)", tmp_path / "fig", tmp_path / "store")
    assert cmd[0] == sys.executable and cmd[1] == rd.SCRIPT
    assert run_dir == tmp_path / "store" / "rf" and cmd[cmd.index("--run-dir") + 1] == str(run_dir)
    assert "--report-only" in cmd and cmd.count("--out") == 1 and cmd[cmd.index("--out") + 1] == str(tmp_path / "fig")
    assert "--eval-checkpoints" in cmd and "(runs:" not in " ".join(cmd)
    cmd, run_dir = rd.redraw_command("python benchmarks/learn_to_walk.py blind --run-dir /abs/run --report-only -- "
                                     "--config experiments/a.json", tmp_path / "fig", tmp_path / "store")
    assert run_dir == Path("/abs/run") and cmd.count("--report-only") == 1
    assert cmd[-3:] == ["--", "--config", "experiments/a.json"]  # the training flags stay after --


def test_a_figure_is_redrawn_from_its_runs_and_one_without_runs_is_left_alone(tmp_path, tiny_run, capsys):
    rd = load()
    docs, store = tmp_path / "docs", tmp_path / "store"
    docs.mkdir()
    shutil.copytree(tiny_run, store / "tiny" / "seed-0")
    here = {"command": "python benchmarks/learn_to_walk.py blind --seeds 1 --run-dir runs/tiny --report-only",
            "date": "then"}
    gone = {"command": "python benchmarks/learn_to_walk.py blind --seeds 0,1 --run-dir runs/gone --report-only",
            "date": "then"}
    (docs / "here_seeds.json").write_text(json.dumps(here))
    (docs / "gone_seeds.json").write_text(json.dumps(gone))
    episodes_before = sorted(p.name for p in (store / "tiny" / "seed-0" / "episodes").rglob("*"))

    assert rd.main(["--docs", str(docs), "--runs", str(store)]) == 0
    redrawn = json.loads((docs / "here_seeds.json").read_text())
    assert redrawn["date"] != "then" and redrawn["per_seed"]["0"]["run_dir"] == str(store / "tiny" / "seed-0")
    assert (docs / "here_seeds.png").stat().st_size > 0
    assert json.loads((docs / "gone_seeds.json").read_text()) == gone and not (docs / "gone_seeds.png").exists()
    assert "gone_seeds.json: needs" in capsys.readouterr().out
    # report-only: nothing was trained into the run
    assert sorted(p.name for p in (store / "tiny" / "seed-0" / "episodes").rglob("*")) == episodes_before


def test_paired_and_calibration_commands_are_redrawn_without_training(tmp_path):
    rd = load()
    cmd, root = rd.redraw_command(
        "python benchmarks/paired_branches.py --make runs/ctl --root runs/pair --seeds 1,2 --control c --steps 150000 "
        "--variant c= --variant 'n3=--n-step 3' --parallel 2 --out docs/old", tmp_path / "fig", tmp_path / "store")
    assert cmd[1] == "benchmarks/paired_branches.py" and root == tmp_path / "store" / "pair"
    assert not {"--make", "--steps", "--parallel", "runs/ctl", "150000"} & set(cmd)  # a redraw never trains
    assert cmd[cmd.index("--variant") + 1] == "c=" and "n3=--n-step 3" in cmd  # the flags stay on record
    assert cmd.count("--out") == 1 and cmd[-1] == str(tmp_path / "fig")
    cmd, run_dir = rd.redraw_command(
        "python benchmarks/critic_calibration.py --run-dir runs/pair/s1-c --checkpoint ckpt-1.msgpack --out d/x",
        tmp_path / "fig", None)
    assert run_dir == Path("runs/pair/s1-c") and "--report-only" not in cmd and "ckpt-1.msgpack" in cmd
    cmd, run_dir = rd.redraw_command("python benchmarks/fall_precursors.py --run-dir runs/r --episodes 300 --out d/y",
                                     tmp_path / "fig", tmp_path / "store")
    assert run_dir == tmp_path / "store" / "r" and cmd[cmd.index("--episodes") + 1] == "300" and cmd[-1] == str(
        tmp_path / "fig")
