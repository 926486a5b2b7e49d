"""The court curriculum (train.court_curriculum): a reset-free run's training court shrinks on schedule in the run's
env steps, its walls moved and never the robot, the episodes record their court, evaluations keep the run's court,
and runners that cannot follow the schedule refuse it by name."""

import gymnasium
import numpy as np
import pytest

import wildwalk  # noqa: F401  (registers wildwalk/OP3Court-v0)
from wildwalk.builders import build_training_env
from wildwalk.config import RunConfig, court_stages, scheduled
from wildwalk.errors import ConfigError, WildwalkError
from wildwalk.replay import EpisodeStore
from wildwalk.training.court_curriculum import CourtCurriculum
from wildwalk.training.inline import InlineRunner
from wildwalk.training.metrics import read_metrics


def test_the_scale_follows_the_stages_then_the_run_court():
    stages = court_stages(("2@100", "1.5@200"))
    assert stages == ((2.0, 100), (1.5, 200))
    assert [scheduled(stages, n, 1.0) for n in (0, 99, 100, 199, 200, 10**6)] == [2.0, 2.0, 1.5, 1.5, 1.0, 1.0]
    assert scheduled((), 0, 1.0) == 1.0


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


def test_an_inline_run_follows_both_schedules_and_evaluates_in_its_own_court(tmp_path):
    """A court curriculum and a fall-penalty ramp in one short run: episodes start in the large court and end in
    the run's, the learner charges the ramp's penalty and then task.fall_penalty, and evaluations keep the court."""
    config = RunConfig().replace("train", agent="blind", steps=260, eval_every_steps=200, log_every_s=0.2,
                                 court_curriculum=("2@120",), fall_penalty_ramp=("5@120",))
    config = config.replace("task", max_episode_steps=60, fall_penalty=20.0)
    config = config.replace("replay", min_replay_steps=50, actors_wait=True)
    config = config.replace("dmpo", policy_hidden=(16, 16), critic_hidden=(16, 16), num_atoms=11, num_samples=4)
    InlineRunner(config, tmp_path / "run", quiet=True).run()
    episodes = sorted(EpisodeStore(tmp_path / "run" / "episodes").load_all(),
                      key=lambda e: e.info["wall_time_start"])
    train = [e.info["reset_info"]["court.side_x"] for e in episodes if not e.info.get("eval")]
    assert train[0] == 8.0 and train[-1] == 4.0 and train == sorted(train, reverse=True)
    evals = [e for e in episodes if e.info.get("eval")]
    assert evals and all("court.side_x" not in e.info["reset_info"] for e in evals)  # the run's own court
    rows = [r for r in read_metrics(tmp_path / "run" / "metrics.jsonl") if r.get("learner") and "fall_penalty" in r]
    assert {r["fall_penalty"] for r in rows if r["env_steps"] < 120} == {5.0}
    assert rows[-1]["fall_penalty"] == 20.0


def test_a_fall_penalty_ramp_is_for_the_op3_court():
    with pytest.raises(ConfigError, match="fall_penalty_ramp"):
        RunConfig().replace("train", env="gym:Pendulum-v1", fall_penalty_ramp=("5@100",))
    with pytest.raises(ConfigError, match="fall_penalty_ramp"):
        RunConfig().replace("train", fall_penalty_ramp=("-5@100",))
