"""Figures, video and the HTML report produced from a tiny real run contain what they claim."""

from __future__ import annotations

import base64
import html
import json
import re

import imageio.v2 as imageio
import numpy as np
import pytest
from scipy import stats

from wildwalk.eval.figures import (court_figures, distributed_rewards, downtime_gap, eval_curve, learning_curves,
                                   mean_and_band, per_robot, uptime_rewards, with_gaps)
from wildwalk.eval.report import build_report, ensure_evaluations
from wildwalk.eval.video import HEIGHT, THIRD_PERSON_WIDTH, record_video
from wildwalk.training.metrics import read_metrics


def _png(path):
    image = imageio.imread(path)
    assert image.ndim == 3 and image.shape[0] >= 300 and image.shape[1] >= 500, image.shape
    assert image[..., :3].std() > 10  # something is drawn
    return image


def test_learning_curves_and_confidence_band(tiny_run, tmp_path):
    ensure_evaluations(tiny_run, episodes=1, seed=11)
    curve = eval_curve(tiny_run, "nominal")  # the run's periodic evaluations and `wildwalk eval nominal` results
    periodic = {r["env_steps"] for r in read_metrics(tiny_run / "metrics.jsonl") if r.get("eval") is True}
    saved = {json.loads(p.read_text())["env_steps"] for p in (tiny_run / "eval").glob("nominal-*[0-9].json")}
    assert saved and set(curve["env_steps"]) == periodic | saved
    assert np.all(curve["experiment_hours"] > 0)

    paths = learning_curves({"blind": [tiny_run]}, tmp_path)
    assert [p.name for p in paths] == ["fig4_return_vs_env_steps.png", "fig4_return_vs_experiment_time.png"]
    for p in paths:
        assert _png(p).shape[1] > 1000  # two panels side by side

    x = curve["env_steps"]
    seeds = [(x, curve["return"]), (x, curve["return"] + 1.0), (x, curve["return"] - 0.5)]
    grid, mean, lower, upper = mean_and_band(seeds, points=5)
    ys = np.stack([np.interp(grid, sx, sy) for sx, sy in seeds])
    half = stats.t.ppf(0.975, 2) * ys.std(axis=0, ddof=1) / np.sqrt(3)
    assert np.allclose(mean, ys.mean(axis=0)) and np.allclose(upper - mean, half) and np.allclose(mean - lower, half)


def test_per_robot_curves_show_downtime_as_gaps(tiny_run, tmp_path):
    rows = [r for r in read_metrics(tiny_run / "metrics.jsonl") if r.get("eval") is False]
    first, second = sorted({r["actor"] for r in rows}, key=str)  # exactly two robots
    base = per_robot(rows)  # (a slow first JIT compile on a loaded machine may already show as a pause)

    # the second robot is stopped for repairs for an hour after its first episode: the rest of its episodes come
    # an hour later, while the first robot's are unchanged
    hour = 3600.0
    start = min(r["time"] for r in rows if r["actor"] == second)
    kept = [{**r, "time": r["time"] + hour} if r["actor"] == second and r["time"] > start else r for r in rows]
    robots = per_robot(kept)
    assert len(robots[second]["time"]) >= 2
    assert robots[second]["down"][1]  # the hour away shows before its second episode, by the default threshold
    # Elsewhere both robots' episodes are judged as before, against the threshold the run's intervals now give
    # (the hour can move the typical interval a little, and under load a slow first JIT compile or a long episode
    # may already look like a pause, with or without it).
    gap = downtime_gap([r["time"] for r in robots.values()])
    before = per_robot(rows, gap)
    assert np.array_equal(robots[first]["down"], before[first]["down"])
    expected = before[second]["down"].copy()
    expected[1] = True
    assert np.array_equal(robots[second]["down"], expected)
    # uptime comes from the robot's own experiment clock, which did not run while it was down ...
    assert np.array_equal(robots[second]["uptime"], base[second]["uptime"])
    assert np.all(np.diff(robots[second]["uptime"]) >= 0) and robots[second]["uptime"][-1] > 0
    # ... and without one, from wall-clock time with the downtime left out
    no_clock = per_robot([{k: v for k, v in r.items() if k != "experiment_time"} for r in kept])
    assert no_clock[second]["uptime"][-1] < no_clock[second]["time"][-1] - no_clock[second]["time"][0] - hour + 60
    x, _ = with_gaps(robots[second]["env_steps"], robots[second]["return"], robots[second]["down"])
    assert np.isnan(x).sum() == robots[second]["down"].sum()  # a break in the line at each downtime

    (tmp_path / "repaired").mkdir()
    (tmp_path / "repaired" / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in kept))
    _png(distributed_rewards(tmp_path / "repaired", tmp_path / "fig5_left.png", sim_run=tiny_run))
    _png(uptime_rewards(tmp_path / "repaired", tmp_path / "fig5_right.png", single_run=tiny_run))


def test_a_robot_with_two_episodes_an_hour_apart_was_down():
    # one interval alone cannot tell a robot's typical one: the run's other robots do
    rows = [{"actor": 0, "time": 5.0 * i, "env_steps": 100 * i, "episode_return": 1.0} for i in range(10)]
    rows += [{"actor": 1, "time": t, "env_steps": 0, "episode_return": 1.0} for t in (3.0, 3603.0)]
    robots = per_robot(rows)
    assert robots[1]["down"].tolist() == [False, True] and not robots[0]["down"].any()
    assert downtime_gap([robots[0]["time"], robots[1]["time"]]) == 50.0  # ten typical 5 s intervals
    assert not per_robot(rows, gap_s=7200.0)[1]["down"].any()  # an explicit threshold wins


def test_learner_figure_draws_each_run_and_the_exact_sgd_ratio(tiny_run, tmp_path):
    from wildwalk.cli import main
    from wildwalk.eval.curves import learner_rows, plot_learner

    rows = learner_rows(tiny_run)
    assert rows and all(r["sgd_per_env_step"] == r["sgd_steps"] / r["env_steps"] for r in rows if r["env_steps"])
    assert main(["plot", "--run-dir", str(tiny_run), "--out", str(tmp_path), "--compare", str(tiny_run)]) == 0
    single, both = _png(tmp_path / "learner.png"), _png(tmp_path / "learner_compare.png")
    assert not np.array_equal(single, both)  # the second run is drawn (in another colour) on the same axes
    empty = tmp_path / "no-learner"
    empty.mkdir()
    (empty / "metrics.jsonl").write_text(json.dumps({"env_steps": 5, "episode_return": 1.0, "eval": False}) + "\n")
    assert plot_learner([empty], tmp_path / "none.png") is None and not (tmp_path / "none.png").exists()


def test_video_shows_both_views(tiny_run, tmp_path):
    info = record_video(tiny_run, tmp_path / "policy.mp4", context="extra-wall", max_steps=15)
    assert info["episode_length"] == 15 and info["frames"] == 16  # the reset frame and one per step
    reader = imageio.get_reader(tmp_path / "policy.mp4")
    frames = [f for f in reader]
    assert len(frames) == 16 and reader.get_meta_data()["fps"] == 20
    assert frames[0].shape == (HEIGHT, HEIGHT + THIRD_PERSON_WIDTH, 3)
    ego, third = frames[-1][:, :HEIGHT], frames[-1][:, HEIGHT:]
    assert ego.std() > 5 and third.std() > 5


def test_report_embeds_figures_table_and_video(tiny_run):
    ensure_evaluations(tiny_run, episodes=1, seed=11)
    figures = court_figures(tiny_run, tiny_run / "figs")
    assert [p.name for p in figures] == ["fig3_trajectories.png", "fig6_wall_reaction.png"]
    for p in figures:
        _png(p)

    page = build_report(tiny_run, video_steps=10).read_text()
    embedded = dict(re.findall(r'data-file="([^"]+)" src="data:[a-z]+/[a-z0-9]+;base64,([^"]+)"', page))
    expected = {"plots/return_vs_env_steps.png", "plots/return_vs_experiment_time.png", "plots/learner.png",
                "report/fig5_rewards_per_robot.png", "report/fig5_reward_vs_uptime.png",
                "report/fig3_trajectories.png", "report/fig6_wall_reaction.png", "videos/policy.mp4"}
    assert expected <= set(embedded)
    for name in expected:  # each embedded asset is exactly the file it names
        assert base64.b64decode(embedded[name]) == (tiny_run / name).read_bytes()
    table = json.loads((tiny_run / "eval" / "table2.json").read_text())
    assert len(table["rows"]) == 6
    for row in table["rows"]:
        assert row["label"] in page and row["source"] in page
        assert f"{row['per_step_reward_mean']:.3f} ± {row['per_step_reward_std']:.3f}" in page
    config = json.loads((tiny_run / "config.json").read_text())
    shown = re.search(r'<pre id="config">(.*?)</pre>', page, re.S).group(1)
    assert json.loads(html.unescape(shown)) == config


@pytest.mark.parametrize("name", ["report", "video"])
def test_commands_are_registered(name):
    from wildwalk.cli import COMMANDS

    assert name in COMMANDS
