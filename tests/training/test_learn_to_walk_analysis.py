"""benchmarks/learn_to_walk.py's analysis of a run's metrics: experiment time across actors and resumes."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[2] / "benchmarks" / "learn_to_walk.py"


@pytest.fixture(scope="module")
def ltw():
    spec = importlib.util.spec_from_file_location("learn_to_walk", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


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
