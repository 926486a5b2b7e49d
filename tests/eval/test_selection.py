"""Choosing a run's best policy by evaluation (``wildwalk eval --select``) and exporting exactly that checkpoint.

A real tiny run with a checkpoint every 50 env steps; its policies are not walkers, so what is checked is which
checkpoints are evaluated, that each is evaluated once, that the choice follows the criterion, and that the exported
policy is the chosen checkpoint's (it evaluates identically on the same seed)."""

from __future__ import annotations

import json

import pytest

from tests.eval.conftest import TINY_RUN
from wildwalk.cli import main
from wildwalk.eval.selection import CACHE_FILE, best_checkpoint, first_meeting
from wildwalk.training.checkpoint import checkpoint_env_steps


def test_the_best_is_the_fastest_that_stays_up_and_a_milestone_the_first():
    rows = [{"checkpoint": "a", "env_steps": 10, "forward_speed_mean": 0.12, "falls_per_min": 0.5},
            {"checkpoint": "b", "env_steps": 20, "forward_speed_mean": 0.31, "falls_per_min": 12.0},  # falls
            {"checkpoint": "c", "env_steps": 30, "forward_speed_mean": 0.22, "falls_per_min": 1.0},
            {"checkpoint": "d", "env_steps": 40, "forward_speed_mean": 0.22, "falls_per_min": 0.0}]
    assert best_checkpoint(rows)["checkpoint"] == "c"  # ties go to the earlier
    assert best_checkpoint(rows, max_falls_per_min=20)["checkpoint"] == "b"
    assert best_checkpoint(rows[1:2]) is None
    assert first_meeting(rows, 0.2)["checkpoint"] == "c" and first_meeting(rows, 0.25) is None


@pytest.fixture(scope="module")
def run_with_checkpoints(tmp_path_factory):
    run = tmp_path_factory.mktemp("select") / "run"
    assert main(["train", "--run-dir", str(run), *TINY_RUN, "--checkpoint-every-steps", "20",
                 "--keep-checkpoints", "0"]) == 0
    return run


def test_select_evaluates_the_chosen_points_once_and_marks_the_best(run_with_checkpoints, capsys, tmp_path):
    run = run_with_checkpoints
    found = checkpoint_env_steps(run / "checkpoints")
    argv = ["eval", "--run-dir", str(run), "--select", "--every", "100", "--episodes", "1", "--seed", "5", "--json"]
    assert main(argv) == 0
    result = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    steps = [r["env_steps"] for r in result["checkpoints"]]
    assert [s // 100 for s in steps] == [1, 2] and len(found) > len(steps)  # the first past 100 and past 200
    assert all(r["episodes"] == 1 and r["falls_per_min"] is not None for r in result["checkpoints"])
    assert all(0 <= r["falls_at_wall"] <= r["falls"] for r in result["checkpoints"])
    steady = [r for r in result["checkpoints"] if r["falls_per_min"] <= 1.0]
    assert result["best"] == (max(steady, key=lambda r: r["forward_speed_mean"]) if steady else None)

    cache = run / CACHE_FILE
    mtime = cache.stat().st_mtime_ns
    assert main(argv) == 0  # everything cached: nothing evaluated again, the same answer
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1]) == result
    assert cache.stat().st_mtime_ns == mtime
    # another context is another evaluation, cached beside the nominal one
    assert main(argv[:-1] + ["--context", "extra-wall", "--json"]) == 0
    assert set(json.loads(cache.read_text())) == {"1@5", "extra-wall/1@5"}

    # `wildwalk plot` draws what was evaluated (both series); a run with no evaluations gets no such figure
    from wildwalk.eval.curves import plot_checkpoints

    assert main(["plot", "--run-dir", str(run), "--out", str(tmp_path / "plots")]) == 0
    png = tmp_path / "plots" / "checkpoints.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
    assert plot_checkpoints(tmp_path / "no-run", tmp_path / "none.png") is None and not (tmp_path / "none.png").exists()


def test_a_selection_keeps_rows_another_process_cached_meanwhile(run_with_checkpoints):
    """Two selections of one run at once (an evaluation loop and a report, two contexts): each row is added to the
    file as it is now, so what the other wrote after this one started survives this one's writes."""
    from wildwalk.eval.selection import evaluate_checkpoints

    run = run_with_checkpoints
    cache = run / CACHE_FILE
    foreign = {"checkpoint-elsewhere.msgpack": {"env_steps": 1, "forward_speed_mean": 0.5, "falls_per_min": 0.0}}

    def meanwhile(name, row):  # after this selection's first row: another process caches one of its own
        if "open/3@6" not in json.loads(cache.read_text()):
            on_disk = json.loads(cache.read_text())
            on_disk["open/3@6"] = foreign
            cache.write_text(json.dumps(on_disk))

    rows = evaluate_checkpoints(run, episodes=1, seed=6, every=100, on_result=meanwhile)
    assert len(rows) == 2  # two rows written after the other process's: neither dropped it
    on_disk = json.loads(cache.read_text())
    assert on_disk["open/3@6"] == foreign
    assert sorted(r["checkpoint"] for r in rows) == sorted(on_disk["1@6"])


def test_export_writes_the_chosen_checkpoint_and_refuses_a_mismatched_evaluation(run_with_checkpoints, tmp_path,
                                                                                 capsys):
    run = run_with_checkpoints
    chosen = checkpoint_env_steps(run / "checkpoints")[1][1]  # not the newest
    assert main(["eval", "--run-dir", str(run), "--checkpoint", chosen, "--episodes", "1", "--seed", "9",
                 "--context", "nominal", "--json"]) == 0
    evaluation = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    (tmp_path / "eval.json").write_text(json.dumps(evaluation))

    # the newest checkpoint is not the one evaluated: refused, naming it, and nothing written
    assert main(["export", "--run-dir", str(run), "--out", str(tmp_path / "wrong"), "--eval-json",
                 str(tmp_path / "eval.json")]) == 2
    assert chosen in capsys.readouterr().err and not (tmp_path / "wrong").exists()
    out = tmp_path / "policy"
    assert main(["export", "--run-dir", str(run), "--checkpoint", chosen, "--out", str(out), "--eval-json",
                 str(tmp_path / "eval.json")]) == 0
    capsys.readouterr()
    provenance = json.loads((out / "provenance.json").read_text())
    assert provenance["source"]["checkpoint"] == chosen and provenance["evaluation"]["checkpoint"] == chosen

    # the exported directory acts exactly as the checkpoint did: same seed, same episodes, same numbers
    assert main(["eval", "--run-dir", str(out), "--episodes", "1", "--seed", "9", "--context", "nominal",
                 "--json"]) == 0
    again = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    for key in ("forward_speed_mean", "steps", "falls", "episode_return_mean"):
        assert again[key] == evaluation[key], key



def test_open_vs_nominal_evaluates_only_the_fast_checkpoints_with_the_walls_away(run_with_checkpoints, tmp_path,
                                                                                  capsys):
    """benchmarks/open_vs_nominal.py: the checkpoints past the speed bar in the cached nominal rows, and only
    those, are evaluated in `open` on the same episodes and seed, cached there, and tabled beside their nominal
    rows."""
    from tests.script_loader import load_script
    from wildwalk.eval.selection import cached_rows

    run = run_with_checkpoints
    assert main(["eval", "--run-dir", str(run), "--select", "--every", "100", "--episodes", "1", "--seed", "6"]) == 0
    nominal = cached_rows(run, "nominal", 1, 6)
    assert len(nominal) == 2
    bar = max(r["forward_speed_mean"] for r in nominal.values())  # only the faster one passes
    script = load_script("benchmarks/open_vs_nominal.py", "open_vs_nominal")
    out = tmp_path / "ovn"
    assert script.main([str(run), "--min-speed", str(bar), "--episodes", "1", "--seed", "6", "--out", str(out)]) == 0
    table = json.loads(out.with_suffix(".json").read_text())
    fastest = max(nominal, key=lambda n: nominal[n]["forward_speed_mean"])
    assert [r["checkpoint"] for r in table["rows"]] == [fastest]
    assert set(cached_rows(run, "open", 1, 6)) == {fastest}
    row = table["rows"][0]
    assert row["nominal"]["forward_speed_mean"] == nominal[fastest]["forward_speed_mean"]
    assert row["open"] == {k: cached_rows(run, "open", 1, 6)[fastest][k]
                           for k in ("forward_speed_mean", "falls_per_min", "falls")}
    assert "walls away" in out.with_suffix(".md").read_text()
