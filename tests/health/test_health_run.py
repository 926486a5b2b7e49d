"""``wildwalk health`` on a fleet with known faults (tests/health/conftest.py): it flags the faulty joints — the
loose knee, robot3's worn servos, the slow link's delay — and no joint of a nominal robot."""

import json

import numpy as np
import pytest
from conftest import BLOCK_STEPS, WINDOW

from wildwalk import cli
from wildwalk.health.run import assess_run
from wildwalk.robot.base import JOINT_NAMES

UPPER = JOINT_NAMES[:8]  # head and arms: unloaded, their servo fits are the sharpest
pytestmark = pytest.mark.slow  # collects the fleet: about 1-2 minutes on the 2-core machine

NOMINAL = ("nominal-a", "nominal-b", "nominal-c")


@pytest.fixture(scope="module")
def report(fleet_run):
    return assess_run(fleet_run, BLOCK_STEPS, WINDOW)


def _flags(report, robot):
    return [f for f in report.flags if f.robot == robot]


def test_every_robot_is_read_and_compared(report):
    assert set(report.robots) == {"nominal-a", "nominal-b", "nominal-c", "robot3", "loose-knee", "slow-link"}
    for robot in report.robots.values():
        assert robot.steps > 0.8 * 6 * 300 and len(robot.blocks) >= 5  # an episode may end in a fall
    # the robots with two disjoint windows are compared with their own history too
    assert sum(len(r.blocks) >= 2 * WINDOW and r.baseline is not None for r in report.robots.values()) >= 4


def test_no_joint_of_a_nominal_robot_is_flagged(report):
    assert [f for f in report.flags if f.robot in NOMINAL] == []
    assert [f for f in report.flags if f.against == "history"] == []  # nobody changed during the run


def test_the_loose_knee_and_only_it(report):
    flags = _flags(report, "loose-knee")
    assert {f.joint for f in flags} == {"l_knee"}
    assert "dead_band" in {f.metric for f in flags}
    knee = JOINT_NAMES.index("l_knee")
    assert report.robots["loose-knee"].current.value["dead_band"][knee] == pytest.approx(0.05, abs=0.008)
    for name in NOMINAL:
        assert report.robots[name].current.value["dead_band"][knee] < 0.01


def test_robot3s_worn_servos(report):
    flags = _flags(report, "robot3")
    damped = {f.joint for f in flags if f.metric == "damping_ratio"}
    assert len(damped & set(UPPER)) >= 6  # damping x1.15 over kp x0.9: zeta up by a fifth
    zeta = {n: np.median(report.robots[n].current.value["damping_ratio"][:8]) for n in ("robot3", *NOMINAL)}
    for name in NOMINAL:
        assert 1.15 < zeta["robot3"] / zeta[name] < 1.5


def test_the_slow_links_delay(report):
    flags = _flags(report, "slow-link")
    assert {f.joint for f in flags if f.metric == "delay_ms"} >= set(UPPER)
    assert {f.metric for f in flags if f.joint in UPPER} == {"delay_ms"}
    delay = {n: np.median(report.robots[n].current.value["delay_ms"][:8]) for n in ("slow-link", *NOMINAL)}
    assert delay["slow-link"] == pytest.approx(35, abs=4)  # the simulator's latency: 35 ms
    for name in NOMINAL:
        assert delay[name] == pytest.approx(20, abs=4)  # and 20 ms


def test_the_command_writes_json_and_a_picture(fleet_run, capsys):
    assert cli.main(["health", "--run-dir", str(fleet_run), "--block-steps", str(BLOCK_STEPS),
                     "--window", str(WINDOW), "--robot", "loose-knee"]) == 0
    out = capsys.readouterr().out
    assert "FLAG l_knee" in out and "dead_band" in out and "nominal-a" not in out
    saved = json.loads((fleet_run / "health.json").read_text())
    assert {(f["robot"], f["joint"]) for f in saved["flags"] if f["robot"] == "loose-knee"} == {("loose-knee", "l_knee")}
    assert len(saved["robots"]["robot3"]["blocks"]) == 6
    png = (fleet_run / "plots" / "health.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    assert cli.main(["health", "--run-dir", str(fleet_run), "--robot", "robot9"]) == 2
    assert "robot9" in capsys.readouterr().err


def test_the_report_has_a_joint_health_section(fleet_run, tmp_path):
    from wildwalk.eval.health_section import health_html
    from wildwalk.eval.report import _figure

    page = health_html(fleet_run, fleet_run / "report", _figure)
    assert "<h2>Joint health</h2>" in page and "loose-knee" in page and 'src="data:image/png;base64,' in page
    assert "l_knee dead_band" in page  # the loose knee is named in its robot's row
    empty = tmp_path / "gym-run"
    (empty / "episodes").mkdir(parents=True)
    assert health_html(empty, empty / "report", _figure) == ""
