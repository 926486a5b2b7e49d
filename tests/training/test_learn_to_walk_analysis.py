"""benchmarks/learn_to_walk.py's analysis of a run's metrics: experiment time across actors and resumes."""

from __future__ import annotations

import json
import signal
import sys

import pytest

from tests.script_loader import load_script


@pytest.fixture(scope="module")
def ltw():
    return load_script("benchmarks/learn_to_walk.py", "learn_to_walk")


def _episode(actor, t, steps, eval_=False):
    return {"actor": actor, "experiment_time": t, "episode_length": 100, "env_steps": steps, "eval": eval_}


def test_experiment_time_is_summed_over_actors_and_continued_across_resumes(ltw):
    rows = [
        _episode(0, 10.0, 100), _episode(1, 12.0, 200),  # two robots, each on its own clock
        _episode(0, 20.0, 300), _episode(1, 25.0, 400),
        _episode("eval", 500.0, 400, eval_=True),  # the held-out evaluation robot counts no time
        _episode(0, 5.0, 500),  # a --resume: actor 0's clock restarts at 0
        _episode(1, 4.0, 600),
    ]
    times = ltw.cumulative_experiment_time(rows)
    assert times[:4] == [10.0, 22.0, 32.0, 45.0]
    assert times[4] is None
    assert times[5:] == [50.0, 54.0]  # 20 + 5 and 25 + 4: nothing lost, nothing counted twice
    evaluation = ltw.evaluations(rows, max_episode_steps=1000)
    assert evaluation[0]["experiment_time_s"] == 45.0  # the training time logged before the evaluation


def _result(walk_025_steps):
    m = None if walk_025_steps is None else {"env_steps": walk_025_steps, "run_experiment_hours": walk_025_steps / 1e5}
    return {"milestones": {"upright": {"env_steps": 1000, "run_experiment_hours": 0.1}, "walk_0.1": None,
                           "walk_0.25": m}}


def test_seed_summary_reports_every_seed_the_median_and_the_worst(ltw):
    summary = ltw.seeds_summary({0: _result(120_000), 1: _result(90_000), 2: _result(150_000)})
    m = summary["walk_0.25"]
    assert m["env_steps_per_seed"] == {0: 120_000, 1: 90_000, 2: 150_000}
    assert m["median_env_steps"] == 120_000 and m["worst_env_steps"] == 150_000 and m["seeds_reached"] == 3
    assert summary["walk_0.1"]["seeds_reached"] == 0 and summary["walk_0.1"]["median_env_steps"] is None


def test_a_seed_that_never_reaches_a_milestone_is_the_worst(ltw):
    """One failed seed makes the worst 'not reached' (None), and moves the median up, not down."""
    m = ltw.seeds_summary({0: _result(100_000), 1: _result(None), 2: _result(80_000)})["walk_0.25"]
    assert m["worst_env_steps"] is None and m["seeds_reached"] == 2
    assert m["median_env_steps"] == 100_000
    m = ltw.seeds_summary({0: _result(100_000), 1: _result(None)})["walk_0.25"]
    assert m["median_env_steps"] is None  # half the seeds never got there


def test_seed_lists_parse(ltw):
    assert ltw.parse_seeds("3") == [0, 1, 2] and ltw.parse_seeds("4,7") == [4, 7] and ltw.parse_seeds(None) is None
    with pytest.raises(ValueError):
        ltw.parse_seeds("0")


def test_checkpoint_milestones_evaluate_the_first_checkpoint_past_each_multiple_only(ltw, tmp_path):
    """What the 10-episode milestone tables rest on: the same env-step points on every seed, each evaluated once,
    and a cached evaluation of a checkpoint outside the selection never moving a milestone."""
    from tests.eval.conftest import TINY_RUN
    from wildwalk.cli import main
    from wildwalk.eval.selection import CACHE_FILE
    from wildwalk.training.checkpoint import checkpoint_env_steps, first_past_each_multiple

    run = tmp_path / "run"
    assert main(["train", "--run-dir", str(run), *TINY_RUN, "--checkpoint-every-steps", "20",
                 "--keep-checkpoints", "0"]) == 0
    found = checkpoint_env_steps(run / "checkpoints")
    assert len(found) >= 4
    # Which checkpoints are first past 100 and 200 depends on when the actors got there (two of them, under load):
    # the skipped one is the latest other checkpoint before 200 (normally the second of the 100 bucket).
    selected = {name for _, name in first_past_each_multiple(found, 100, 200)}
    skipped = [name for steps, name in found if steps < 200 and name not in selected][-1]
    cache = run / CACHE_FILE
    cache.write_text(json.dumps({"1@5": {skipped: {"env_steps": 150, "sgd_steps": 1, "forward_speed_mean": 9.0,
                                                   "falls": 0, "falls_per_min": 0.0, "episode_length_mean": 40,
                                                   "episodes": 1}}}))

    result = ltw.evaluate_checkpoints(run, episodes=1, seed=5, max_falls_per_min=1.0, every=100)
    assert [r["env_steps"] // 100 for r in result["checkpoints"]] == [1, 2]
    assert result["milestones"]["walk_0.25"] is None  # the skipped checkpoint's 9 m/s is not a milestone
    cached = json.loads(cache.read_text())["1@5"]
    assert len(cached) == 3 and skipped in cached
    mtime = cache.stat().st_mtime_ns
    training = ltw.read_rows(run)
    assert [r["training_falls"] for r in result["checkpoints"]] == [
        ltw.training_falls(training, r["env_steps"]) for r in result["checkpoints"]]
    assert ltw.evaluate_checkpoints(run, episodes=1, seed=5, max_falls_per_min=1.0, every=100) == result
    assert cache.stat().st_mtime_ns == mtime  # nothing evaluated twice


def _script(tmp_path, body: str) -> list[str]:
    path = tmp_path / "train.py"
    path.write_text(body)
    return [sys.executable, str(path)]


def test_a_training_process_killed_by_a_signal_is_resumed_and_a_bad_exit_is_not(ltw, tmp_path):
    # a stand-in for `wildwalk train`: segfaults (as a GL driver can) on its first two starts, then finishes
    marker = tmp_path / "starts"
    cmd = _script(tmp_path, f"import os, signal, pathlib\n"
                            f"p = pathlib.Path({str(marker)!r})\n"
                            f"n = int(p.read_text()) if p.exists() else 0\n"
                            f"p.write_text(str(n + 1))\n"
                            f"if n < 2:\n    os.kill(os.getpid(), signal.SIGSEGV)\n")
    with (tmp_path / "log").open("w") as log:
        code, interrupted, stopped = ltw.supervise(lambda: cmd, log, lambda: False, 0.05, max_restarts=5)
    assert (code, interrupted, stopped) == (0, False, False) and marker.read_text() == "3"

    marker.unlink()
    with (tmp_path / "log").open("w") as log:  # more crashes than restarts allowed: gives up with the crash
        code, _, _ = ltw.supervise(lambda: cmd, log, lambda: False, 0.05, max_restarts=1)
    assert code == -signal.SIGSEGV and marker.read_text() == "2"

    bad = _script(tmp_path, "import sys\nsys.exit(2)\n")  # e.g. a bad setting: restarting would fail again
    with (tmp_path / "log").open("w") as log:
        code, _, _ = ltw.supervise(lambda: bad, log, lambda: False, 0.05, max_restarts=5)
    assert code == 2


def test_a_poll_that_asks_to_stop_sends_one_sigterm(ltw, tmp_path):
    ready = tmp_path / "ready"
    cmd = _script(tmp_path, "import pathlib, signal, sys, time\n"
                            "signal.signal(signal.SIGTERM, lambda *a: sys.exit(0))\n"
                            f"pathlib.Path({str(ready)!r}).touch()\n"
                            "time.sleep(30)\nsys.exit(3)\n")
    with (tmp_path / "log").open("w") as log:  # stop once it is up (its SIGTERM handler in place)
        code, interrupted, stopped = ltw.supervise(lambda: cmd, log, ready.exists, 0.1, max_restarts=5)
    assert (code, interrupted, stopped) == (0, False, True)


def _evaluated(*rows):
    """A seed's result with 10-episode checkpoint evaluations (env steps, m/s, falls/min), as the benchmark makes."""
    from wildwalk.eval.selection import best_checkpoint

    checkpoints = [{"env_steps": n, "forward_speed_mean": v, "falls_per_min": f} for n, v, f in rows]
    best = best_checkpoint(checkpoints, 1.0)
    return {"checkpoint_evals": {"checkpoints": checkpoints, "every_env_steps": 10_000,
                                 "best_steady": None if best is None else dict(best)}}


def test_best_steady_checkpoints_say_by_how_much_each_seed_misses_the_target(ltw):
    """The number a missed milestone is reported with: per seed the fastest checkpoint at <= 1 fall/min (a fast
    checkpoint that falls does not count), the median and the worst over seeds, and target / speed."""
    per_seed = {0: _evaluated((10_050, 0.30, 12.0), (20_100, 0.125, 0.8), (30_000, 0.05, 0.0)),
                1: _evaluated((10_000, 0.0625, 1.0), (20_000, 0.02, 0.0)),
                2: _evaluated((10_020, 0.40, 30.0))}  # never steady: counts 0 m/s, the worst
    s = ltw.best_steady_summary(per_seed)
    assert s["speed_per_seed"] == {0: 0.125, 1: 0.0625, 2: 0.0}
    assert s["env_steps_per_seed"] == {0: 20_100, 1: 10_000, 2: None}
    assert s["median_speed"] == 0.0625 and s["worst_speed"] == 0.0 and s["seeds_at_target"] == 0
    assert s["short_by_best_seed"] == pytest.approx(2.0) and s["short_by_worst_seed"] is None
    assert ltw.best_steady_summary({0: per_seed[0], 1: {"milestones": {}}}) is None  # one seed not evaluated


def test_best_steady_within_a_budget_ignores_later_checkpoints(ltw):
    """A run trained past the issue's budget is judged at the budget from the same evaluations: a faster steady
    checkpoint after it does not count there, and a seed steady only after it counts 0 m/s."""
    per_seed = {0: _evaluated((100_000, 0.08, 0.5), (150_320, 0.11, 0.9), (160_100, 0.20, 0.4)),
                1: _evaluated((140_000, 0.30, 5.0), (150_200, 0.35, 4.0), (290_000, 0.09, 0.6))}
    whole = ltw.best_steady_summary(per_seed)
    assert whole["speed_per_seed"] == {0: 0.20, 1: 0.09} and whole["within_env_steps"] is None
    budget = ltw.best_steady_summary(per_seed, within=150_000)
    # the first checkpoint past 150k is the one a 150k run closes with: inside; the next is not. Seed 1 is only
    # fast-and-falling by then: 0 m/s.
    assert budget["speed_per_seed"] == {0: 0.11, 1: 0.0}
    assert budget["env_steps_per_seed"] == {0: 150_320, 1: None}
    assert budget["within_env_steps"] == 150_000 and budget["worst_speed"] == 0.0
    for n, c in enumerate(per_seed[0]["checkpoint_evals"]["checkpoints"]):  # falls to each, as the benchmark adds
        c["training_falls"] = 10 * (n + 1)
    assert ltw.best_steady_summary(per_seed, within=150_000)["training_falls_per_seed"] == {0: 20, 1: None}
    assert [c["env_steps"] for c in ltw.up_to(per_seed[0]["checkpoint_evals"]["checkpoints"][::-1], 150_000)] == [
        100_000, 150_320]
    # the falls limit is the one asked: at 0.4 falls/min no checkpoint within 150k is steady
    assert ltw.best_steady_summary(per_seed, max_falls_per_min=0.4, within=150_000)["speed_per_seed"] == {0: 0.0, 1: 0.0}


def test_checkpoint_table_has_a_column_per_grid_step_and_the_best_steady_checkpoint(ltw):
    per_seed = {0: _evaluated((10_050, 0.30, 12.0), (20_100, 0.125, 0.8), (40_000, 0.05, 0.0)),
                2: _evaluated((10_020, 0.40, 30.0))}
    per_seed[0]["training_falls"] = 1234
    per_seed[0]["checkpoint_evals"]["best_steady"]["training_falls"] = 456
    lines = ltw.checkpoint_table(per_seed, 10_000, label="mean bootstrap").splitlines()
    assert lines[0] == ("| run | 10k | 20k | 30k | 40k | mean | best at ≤ 1 fall/min "
                        "| training falls to it / in all |")
    assert lines[1].count("|---") == 8
    assert lines[2] == ("| seed 0, mean bootstrap | 0.300/12.00 | 0.125/0.80 |  | 0.050/0.00 | 0.158/4.27 "
                        "| 0.125 (20k) | 456 / 1,234 |")
    assert lines[3] == "| seed 2, mean bootstrap | 0.400/30.00 |  |  |  | 0.400/30.00 | — | — / ? |"
    assert len(lines) == 4


def _training_episode(steps, fell=False, terminated=False, eval_=False):
    return {"actor": 0, "experiment_time": steps / 20.0, "episode_length": 100, "env_steps": steps, "eval": eval_,
            "fell": fell, "terminated": terminated, "forward_speed_mean": 0.1}


def test_training_falls_count_falls_and_terminations_of_training_episodes_up_to_a_point(ltw):
    """A real robot's cost: every training episode that ended in a fall (the true-pose flag or the IMU's
    termination), never an evaluation episode's, and only those logged by the point asked."""
    rows = [_training_episode(100, fell=True), _training_episode(200), _training_episode(300, terminated=True),
            _training_episode(300, fell=True, eval_=True),  # the held-out evaluation robot's fall: not training
            {"learner": True, "env_steps": 350, "sgd_steps": 350},  # a learner row: no episode
            _training_episode(400, fell=True, terminated=True)]  # one fall, however many flags say so
    assert ltw.training_falls(rows) == 3
    assert ltw.training_falls(rows, 300) == 2 and ltw.training_falls(rows, 99) == 0
    marked = ltw.with_training_falls({"walk_0.1": {"env_steps": 300, "forward_speed_mean": 0.1}, "walk_0.25": None},
                                     rows)
    assert marked == {"walk_0.1": {"env_steps": 300, "forward_speed_mean": 0.1, "training_falls": 2},
                      "walk_0.25": None}


def test_a_runs_report_and_the_seed_summary_carry_the_falls_to_each_milestone(ltw, tmp_path):
    """From a real metrics file on disk: the analysis counts the falls before the first evaluation that walks,
    and the seed summary reports them per seed next to the env steps."""
    rows = [_training_episode(1000 * k, fell=k % 2 == 0) for k in range(1, 9)]  # falls at 2k, 4k, 6k, 8k
    for steps, speed in ((3000, 0.02), (5000, 0.15), (9000, 0.30)):
        rows += [{**_training_episode(steps, eval_=True), "actor": "eval", "episode_length": 1000,
                  "forward_speed_mean": speed} for _ in range(2)]
    run = tmp_path / "seed-0"
    run.mkdir()
    (run / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    result = ltw.analyse(run, max_falls_per_min=1.0, bucket=10_000)
    assert result["training_falls"] == 4
    assert result["milestones"]["walk_0.1"]["env_steps"] == 5000
    assert result["milestones"]["walk_0.1"]["training_falls"] == 2  # the falls at 2k and 4k
    assert result["milestones"]["walk_0.25"]["training_falls"] == 4
    summary = ltw.seeds_summary({0: result, 1: {"milestones": {"upright": None, "walk_0.1": None,
                                                                 "walk_0.25": None}}})
    assert summary["walk_0.1"]["training_falls_per_seed"] == {0: 2, 1: None}
