"""The court curriculum (train.court_curriculum): a reset-free run's training court shrinks on schedule in the run's
env steps, its walls moved and never the robot, the episodes record their court, evaluations keep the run's court,
and runners that cannot follow the schedule refuse it by name."""

import gymnasium
import numpy as np
import pytest

import wildwalk  # noqa: F401  (registers wildwalk/OP3Court-v0)
from wildwalk.builders import build_training_env
from wildwalk.config import RunConfig
from wildwalk.errors import ConfigError, WildwalkError
from wildwalk.replay import EpisodeStore
from wildwalk.training.court_curriculum import CourtCurriculum, court_scale
from wildwalk.training.inline import InlineRunner


def test_the_scale_follows_the_stages_then_the_run_court():
    stages = ((2.0, 100), (1.5, 200))
    assert [court_scale(stages, n) for n in (0, 99, 100, 199, 200, 10**6)] == [2.0, 2.0, 1.5, 1.5, 1.0, 1.0]
    assert court_scale((), 0) == 1.0


def test_bad_stages_are_refused_by_name():
    for bad in (("2@100", "1.5@50"), ("2",), ("two@100",), ("9@100",), ("0@100",)):
        with pytest.raises(ConfigError, match="court_curriculum"):
            RunConfig().replace("train", court_curriculum=bad)


def test_the_walls_move_in_as_the_run_goes_on_and_the_robot_is_never_moved():
    steps = {"n": 0}
    env = gymnasium.make("wildwalk/OP3Court-v0", agent="blind", reset_mode="standup",
                         sim_options={"start_pose": (0.3, 0.0, 0.0)})
    env = CourtCurriculum(env, ((2.0, 100), (1.5, 200)), lambda: steps["n"])
    robot = env.unwrapped.robot
    try:
        _, info = env.reset(seed=5)
        assert info["court"]["side_x"] == 8.0 and robot.world.layout.half_x == 4.0  # the lab's 4 m court × 2
        for n, side in ((150, 6.0), (250, 4.0)):
            for _ in range(5):
                env.step(np.zeros(20, np.float32))
            steps["n"] = n
            before = robot.true_pose()[0]
            _, info = env.reset()
            assert info["court"] == {"side_x": side, "side_y": side, "pen_shift": 0.0}
            assert robot.world.layout.half_x == side / 2
            # reset-free: the robot stands where it stood (no teleport), only the walls moved
            assert np.linalg.norm(robot.true_pose()[0][:2] - before[:2]) < 0.05
    finally:
        env.close()


def test_a_robot_whose_walls_cannot_be_moved_refuses_the_curriculum():
    env = gymnasium.make("Pendulum-v1")
    with pytest.raises(ConfigError, match="court_curriculum"):
        CourtCurriculum(env, ((2.0, 100),), lambda: 0)
    env.close()
    config = RunConfig().replace("train", agent="blind", court_curriculum=("2@100",))
    with pytest.raises(WildwalkError, match="inline runner"):
        build_training_env(config, seed=0)  # a runner that cannot tell the run's env steps


def test_an_inline_run_trains_in_the_large_court_first_and_evaluates_in_its_own(tmp_path):
    config = RunConfig().replace("train", agent="blind", steps=260, eval_every_steps=200, log_every_s=1.0,
                                 court_curriculum=("2@120",))
    config = config.replace("task", max_episode_steps=60)
    config = config.replace("replay", min_replay_steps=50, actors_wait=True)
    config = config.replace("dmpo", policy_hidden=(16, 16), critic_hidden=(16, 16), num_atoms=11, num_samples=4)
    InlineRunner(config, tmp_path / "run", quiet=True).run()
    episodes = sorted(EpisodeStore(tmp_path / "run" / "episodes").load_all(),
                      key=lambda e: e.info["wall_time_start"])
    train = [e.info["reset_info"]["court.side_x"] for e in episodes if not e.info.get("eval")]
    assert train[0] == 8.0 and train[-1] == 4.0 and train == sorted(train, reverse=True)
    evals = [e for e in episodes if e.info.get("eval")]
    assert evals and all("court.side_x" not in e.info["reset_info"] for e in evals)  # the run's own court
