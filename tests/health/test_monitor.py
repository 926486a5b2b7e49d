"""Live joint health: the learner core logs a warning row the moment a robot's joint crosses its threshold."""

import itertools

import numpy as np
import pytest
from conftest import BLOCK_STEPS, WINDOW

from wildwalk.config import RunConfig
from wildwalk.health.monitor import HealthMonitor
from wildwalk.replay import EpisodeStore
from wildwalk.training.metrics import read_metrics

pytestmark = pytest.mark.slow  # collects the fleet: about 1-2 minutes on the 2-core machine

NOMINAL = ("nominal-a", "nominal-b", "nominal-c")


@pytest.fixture(scope="module")
def interleaved(fleet_run):
    """The fleet's episodes as a learner receives them from robots working at once: round robin."""
    per_robot: dict[str, list] = {}
    for episode in EpisodeStore(fleet_run / "episodes").load_all():
        per_robot.setdefault(episode.info["robot"], []).append(episode)
    rounds = itertools.zip_longest(*per_robot.values())
    return [e for batch in rounds for e in batch if e is not None]


def test_a_warning_as_soon_as_the_loose_knee_has_a_window(interleaved):
    monitor = HealthMonitor(BLOCK_STEPS, WINDOW)
    rows, seen = [], {}
    for episode in interleaved:
        name = episode.info["robot"]
        seen[name] = seen.get(name, 0) + 1
        for row in monitor.observe(episode):
            rows.append((seen[row["robot"]], row))
    knee = [(n, r) for n, r in rows if (r["robot"], r["joint"], r["metric"]) == ("loose-knee", "l_knee", "dead_band")]
    assert knee and knee[0][0] == WINDOW  # at the loose-knee robot's third episode: its first full window
    assert knee[0][1]["against"] == "fleet" and knee[0][1]["value"] == pytest.approx(0.05, abs=0.01)
    assert not [r for _, r in rows if r["robot"] in NOMINAL]
    assert not [r for _, r in rows if r["robot"] == "loose-knee" and r["joint"] != "l_knee"]
    assert len(knee) == 1  # it stays raised to the end, and is reported once
    assert ("loose-knee", "l_knee", "dead_band", "fleet") in monitor.flags()


def test_the_learner_core_logs_the_warning(tmp_path, interleaved):
    from wildwalk.training.inline import InlineRunner

    config = RunConfig().replace("train", agent="blind", steps=1_000_000, eval_every_steps=0)
    config = config.replace("dmpo", policy_hidden=(16, 16), critic_hidden=(16, 16), num_atoms=11, num_samples=4)
    runner = InlineRunner(config, tmp_path / "run", quiet=True, local_actors=0)
    runner.health = HealthMonitor(BLOCK_STEPS, WINDOW)  # the test's small blocks (the default is 1000 steps)
    try:
        for episode in interleaved:
            runner.insert_episode(episode)
    finally:
        runner.metrics.close()
    warnings = [r for r in read_metrics(tmp_path / "run" / "metrics.jsonl") if r.get("health_warning")]
    assert {(r["robot"], r["joint"]) for r in warnings if r["robot"] == "loose-knee"} == {("loose-knee", "l_knee")}
    assert not [r for r in warnings if r["robot"] in NOMINAL]
    first = next(r for r in warnings if r["robot"] == "loose-knee")
    assert first["env_steps"] < sum(len(e) for e in interleaved) / 2  # live: in the first half of the run
    assert np.isfinite(first["score"]) and first["score"] > 1 and "time" in first
    tb = list((tmp_path / "run").glob("events.out.tfevents.*"))
    assert tb and tb[0].stat().st_size > 0
