"""benchmarks/circling_and_walls.py: checkpoints are grouped by how fast they turn and training episodes by how
much of them was spent at a wall, from the files a run keeps (planted here with known values)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tests.script_loader import load_script
from wildwalk.eval.selection import CACHE_FILE, NOMINAL, cache_key


@pytest.fixture(scope="module")
def cw():
    return load_script("benchmarks/circling_and_walls.py", "circling_and_walls")


def _row(steps, turn, speed, falls_per_min, wall_share, falls, at_wall):
    return {"env_steps": steps, "turn_rate_abs_mean": turn, "forward_speed_mean": speed,
            "falls_per_min": falls_per_min, "wall_contact_fraction": wall_share, "falls": falls,
            "falls_at_wall": at_wall}


def _episode(path, version, steps, wall, paid, true, eval_=False):
    info = {"eval": eval_, "invalid": False, "terminated": False, "policy_version": version,
            "final_info": {"steps": steps},
            "step_info_mean": {"eval.wall_contact": wall, "reward_terms.velocity": paid, "eval.forward_speed": true}}
    np.savez(path, info=np.frombuffer(json.dumps(info).encode(), np.uint8))


@pytest.fixture
def run(tmp_path):
    run = tmp_path / "run"
    (run / "episodes").mkdir(parents=True)
    (run / "config.json").write_text("{}")
    rows = {"ckpt-a": _row(10_000, 0.05, 0.30, 9.0, 0.5, 9, 9),  # before --from-steps: left out
            "ckpt-b": _row(60_000, 0.05, 0.04, 2.0, 0.40, 4, 4),  # straight, at a wall
            "ckpt-c": _row(70_000, 0.08, 0.06, 0.0, 0.20, 0, 0),
            "ckpt-d": _row(80_000, 0.40, 0.20, 0.5, 0.02, 1, 0)}  # circling, off the walls
    other = {"ckpt-b": _row(60_000, 0.9, 0.5, 0.0, 0.0, 0, 0)}  # another context: not read
    (run / CACHE_FILE).write_text(json.dumps({cache_key(NOMINAL, 10, 777): rows,
                                              cache_key("open", 10, 777): other}))
    _episode(run / "episodes" / "e0.npz", 60_000, 100, 0.0, 0.10, 0.10)
    _episode(run / "episodes" / "e1.npz", 70_000, 300, 0.0, 0.20, 0.18)
    _episode(run / "episodes" / "e2.npz", 80_000, 200, 0.5, 0.06, 0.02)
    _episode(run / "episodes" / "e3.npz", 10_000, 500, 0.5, 0.9, 0.0)  # before --from-steps
    _episode(run / "episodes" / "e4.npz", 90_000, 500, 0.0, 0.9, 0.9, eval_=True)  # an evaluation episode
    return run


def test_checkpoints_are_grouped_by_turn_rate(cw, run):
    table = {r["turn_rate"]: r for r in cw.circling_table([run], 10, 777, 50_000)}
    assert set(table) == {"[0, 0.1)", "[0.3, 0.45)"}
    straight, circling = table["[0, 0.1)"], table["[0.3, 0.45)"]
    assert straight["checkpoints"] == 2 and circling["checkpoints"] == 1
    assert straight["speed_median"] == pytest.approx(0.05) and straight["wall_contact_median"] == pytest.approx(0.3)
    assert straight["falls_at_wall_share"] == 1.0 and straight["steady_share"] == 0.5
    assert circling["falls_at_wall_share"] == 0.0 and circling["steady_share"] == 1.0


def test_training_episodes_are_grouped_by_wall_share_weighted_by_steps(cw, run):
    table = {r["wall_share"]: r for r in cw.wall_pay_table([run], 50_000)}
    assert set(table) == {"none", "30 % or more"}
    clear, wall = table["none"], table["30 % or more"]
    assert (clear["episodes"], clear["steps"]) == (2, 400)
    assert clear["paid_speed"] == pytest.approx((0.1 * 100 + 0.2 * 300) / 400)
    assert clear["true_speed"] == pytest.approx((0.1 * 100 + 0.18 * 300) / 400)
    assert (wall["episodes"], wall["paid_speed"], wall["true_speed"]) == (1, pytest.approx(0.06), pytest.approx(0.02))


def test_main_writes_both_tables_and_refuses_what_is_not_a_run(cw, run, tmp_path):
    out = tmp_path / "docs" / "cw"
    assert cw.main([str(run), "--out", str(out)]) == 0
    data = json.loads(out.with_suffix(".json").read_text())
    assert len(data["circling"]) == 2 and len(data["wall_pay"]) == 2
    assert data["command"].startswith("python benchmarks/circling_and_walls.py")
    assert "30 % or more" in out.with_suffix(".md").read_text()
    with pytest.raises(SystemExit):
        cw.main([str(tmp_path / "nothing"), "--out", str(out)])
