"""benchmarks/wall_signals.py: it pairs each evaluation's ground-truth wall contact with the sensors of the same
steps, and its detection rates find a signal that does mark wall contact (and no such power in noise)."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from tests.script_loader import load_script
from wildwalk.task.history import PROPRIO_LAYOUT, PROPRIO_SIZE


@pytest.fixture(scope="module")
def ws():
    return load_script("benchmarks/wall_signals.py", "wall_signals")


def test_each_evaluation_episode_is_paired_with_its_own_stored_observations(ws, tiny_run, tmp_path):
    from wildwalk.eval.evaluate import evaluate

    run = tmp_path / "run"
    # the shared run without what other tests evaluated (some of their records keep no episodes)
    shutil.copytree(tiny_run, run, ignore=shutil.ignore_patterns("eval", "eval_episodes"))
    for seed in (1, 2):  # the same checkpoint twice: each record must find its own episodes
        evaluate(run, "nominal", 3, seed=seed)
    records = sorted((run / "eval").glob("*.trajectories.json"))
    expected = [len(e["wall_contact"]) for r in records for e in json.loads(r.read_text())["episodes"]]
    paired = list(ws.paired_episodes(run, 0, float("inf")))
    assert [len(wall) for _, wall, _ in paired] == expected
    for proprio, wall, _ in paired:
        assert len(proprio) == len(wall) + 1  # one observation more than steps
        assert all(len(x) == len(wall) for x in ws.step_signals(proprio).values())
    assert list(ws.paired_episodes(run, 10**9, float("inf"))) == []  # the checkpoint filter applies


def _episode(rng, steps=400, planted=True):
    """Observations whose newest accelerometer x reads -5 m/s² on wall-contact steps (if ``planted``), noise
    elsewhere and in every other sensor."""
    proprio = rng.normal(size=(steps + 1, PROPRIO_SIZE)).astype(np.float32)
    wall = np.zeros(steps, bool)
    wall[100:110] = wall[300:303] = True
    if planted:
        accel = proprio[:, PROPRIO_LAYOUT["accel"]].reshape(steps + 1, 5, 3)
        accel[1:, -1, 0] = np.where(wall, -5.0, rng.normal(size=steps))
        proprio[:, PROPRIO_LAYOUT["accel"]] = accel.reshape(steps + 1, 15)
    return proprio, wall, False


def test_a_signal_that_marks_wall_contact_is_detected_and_noise_is_not(ws):
    rng = np.random.default_rng(0)
    result = ws.analyse(_episode(rng) for _ in range(4))
    planted = result["signals"]["backward specific force, -accel x (m/s^2)"]
    assert planted["detects_at_0.01_false_alarms"] == 1.0
    noise = result["signals"]["roll-pitch rate (rad/s)"]
    assert noise["detects_at_0.05_false_alarms"] < 0.2
    assert result["contact_steps"] == 4 * 13 and result["contact_bouts"] == 8
    assert result["contact_bout_steps_median"] == pytest.approx(6.5)
    # steps within 2 s of a contact are neither "contact" nor "clear"
    assert result["clear_steps"] < result["steps"] - result["contact_steps"]


def test_no_paired_episode_is_a_clear_error(ws, tmp_path):
    (tmp_path / "eval").mkdir()
    (tmp_path / "eval_episodes").mkdir()
    with pytest.raises(SystemExit, match="no nominal evaluation episode"):
        ws.analyse(ws.paired_episodes(tmp_path, 0, float("inf")))


def test_training_phases_count_every_training_episode_once(ws, tiny_run):
    from wildwalk.replay import EpisodeStore

    stored = [e for e in EpisodeStore(tiny_run / "episodes").load_all()
              if not e.info.get("eval") and not e.info.get("invalid")]
    phases = ws.training_phases(tiny_run, 100)
    assert sum(p["episodes"] for p in phases) == len(stored) > 0
    assert [p["from"] for p in phases] == sorted({p["from"] for p in phases})
    falls = sum(bool(e.info["terminated"]) for e in stored)
    assert sum(p["ended_in_fall"] * p["episodes"] for p in phases) == pytest.approx(falls)
    for p in phases:
        assert 0.0 <= p["touched_wall"] <= 1.0 and p["falls_per_min"] >= 0.0
