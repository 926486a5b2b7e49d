"""``wildwalk probe --ros``: probe episodes through the real-robot path (RosOP3 against the emulator
over a real ROS master) land in a run directory as ``wildwalk health`` and ``wildwalk calibrate`` read them (the
README's calibrate-through-ROS numbers come from it). Their timing is checked by test_ros_timing.py: a lag measured
from a real-time probe on a loaded 2-core machine says as much about the load as about the driver."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from wildwalk.health.signals import episode_signals

pytestmark = pytest.mark.filterwarnings("ignore:notifyAll:DeprecationWarning")


def test_probe_episodes_through_ros_land_in_the_run(emulator, tmp_path):
    from wildwalk.replay import EpisodeStore

    out = subprocess.run([sys.executable, "-m", "wildwalk.cli", "probe", "--run-dir", str(tmp_path), "--ros",
                          "--name", "emulated", "--episodes", "1", "--steps", "40"],
                         capture_output=True, text=True, timeout=240, env=os.environ.copy())
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-2000:]
    (episode,) = list(EpisodeStore(tmp_path / "episodes").load_all())
    assert episode.info["robot"] == "emulated" and not episode.info["invalid"] and len(episode.actions) >= 20
    signals = episode_signals(episode)
    assert signals.command[1:].std(axis=0).min() > 0.005  # the noise probe moved every joint's target
