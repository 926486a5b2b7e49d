"""A resumed run continues the experiment time: each process's env starts its clock at 0, the rows must not."""

import gymnasium
import numpy as np
from gymnasium import spaces

from wildwalk.config import RunConfig
from wildwalk.training.inline import InlineRunner
from wildwalk.training.metrics import read_metrics


class ClockEnv(gymnasium.Env):
    """20-step episodes; ``info["experiment_time"]`` counts 0.05 s per step from this env's creation, like the
    OP3 court's experiment clock."""

    observation_space = spaces.Box(-1.0, 1.0, (3,), np.float32)
    action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)

    def __init__(self):
        self._t, self._steps = 0.0, 0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self._steps = 0
        return np.zeros(3, np.float32), {"experiment_time": self._t}

    def step(self, action):
        self._t += 0.05
        self._steps += 1
        return np.zeros(3, np.float32), 0.0, False, self._steps >= 20, {"experiment_time": self._t}


gymnasium.register("wildwalk-test/Clock-v0", entry_point=ClockEnv)


def _config(steps):
    config = RunConfig().replace("train", env="gym:wildwalk-test/Clock-v0", steps=steps, eval_every_steps=0,
                                 log_every_s=0.5)
    config = config.replace("replay", min_replay_steps=20, actors_wait=True, compress_episodes=False)
    return config.replace("dmpo", policy_hidden=(8,), critic_hidden=(8,), num_atoms=5, num_samples=2)


def test_experiment_time_is_continued_across_resume(tmp_path):
    run = tmp_path / "run"
    InlineRunner(_config(100), run, quiet=True).run()
    InlineRunner(_config(200), run, resume=True, quiet=True).run()
    times = [r["experiment_time"] for r in read_metrics(run / "metrics.jsonl") if "episode_length" in r]
    assert len(times) == 10
    assert all(b > a for a, b in zip(times, times[1:])), times  # no drop back to 0 at the resume
    assert abs(times[-1] - 200 * 0.05) < 1e-6  # 200 steps of 50 ms in all


def test_raising_the_ratio_on_resume_with_waiting_actors_says_what_they_wait_for(tmp_path, capsys):
    run = tmp_path / "run"
    InlineRunner(_config(100), run, quiet=True).run()  # ratio 0.25: 25 SGD steps for 100 env steps
    capsys.readouterr()
    resumed = _config(120).replace("replay", sgd_per_env_step=1.0)
    InlineRunner(resumed, run, resume=True, quiet=True).run()
    out = capsys.readouterr().err  # progress and log lines go to stderr
    assert "the learner owes 75 SGD steps" in out
    assert "actors wait" in out
