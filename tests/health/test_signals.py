"""Stored episodes already hold, per step, the commanded and the measured joint positions: recovered exactly."""

import numpy as np
import pytest

from wildwalk.actor import Actor
from wildwalk.health.probe import NoisePolicy
from wildwalk.health.run import read_episode, robot_name
from wildwalk.health.signals import episode_signals, from_proprio, history_length
from wildwalk.replay import EpisodeStore
from wildwalk.task.config import TaskConfig
from wildwalk.task.env import OP3CourtEnv


@pytest.mark.parametrize("history", [5, 3])
def test_commands_and_measurements_come_back_from_a_stored_episode(tmp_path, history):
    env = OP3CourtEnv(agent="blind", seed=4, reset_mode="teleport", config=TaskConfig(history_length=history))
    sent, read = [], []
    act = env.robot.act

    def recording_act(targets):  # what really went to the robot and what it really answered
        frame = act(targets)
        sent.append(np.array(targets))
        read.append(frame.joint_pos.copy())
        return frame

    env.robot.act = recording_act
    try:
        episode = Actor(env, NoisePolicy(), None, actor_id=0, seed=1, location="lab", max_episode_steps=40).run_episode()
    finally:
        env.close()
    path = EpisodeStore(tmp_path / "episodes").write(episode)
    info, signals = read_episode(path)  # only info and obs.proprio are read
    assert info["episode_id"] == episode.info["episode_id"] and robot_name(info) == "lab/actor-0"
    assert len(signals) == len(episode) == len(sent) == 40
    np.testing.assert_allclose(signals.command[1:], np.array(sent), atol=1e-6)  # float32 storage
    np.testing.assert_allclose(signals.measured[1:], np.array(read), atol=1e-6)
    np.testing.assert_allclose(signals.measured, episode_signals(episode).measured)
    assert np.allclose(np.linalg.norm(signals.gravity, axis=1), 1.0, atol=1e-5)


def test_a_proprio_vector_of_another_shape_is_refused():
    assert history_length(262) == 5 and history_length(106) == 2
    with pytest.raises(ValueError, match="width 3"):
        from_proprio(np.zeros((5, 3)))
    with pytest.raises(ValueError, match="width 263"):
        history_length(263)
