"""A short end-to-end training run of each agent variant (vision, pose, blind) on the simulated OP3 court."""

import pytest

from wildwalk.config import RunConfig
from wildwalk.replay import EpisodeStore
from wildwalk.training.evaluation import summarize
from wildwalk.training.inline import InlineRunner
from wildwalk.training.metrics import read_metrics

OBS_KEYS = {"vision": {"proprio", "pixels"}, "pose": {"proprio", "pose"}, "blind": {"proprio"}}


@pytest.mark.parametrize("agent", ["vision", "pose", "blind"])
def test_short_run_on_the_court(tmp_path, agent):
    config = RunConfig()
    config = config.replace("train", agent=agent, steps=150, eval_every_steps=100, log_every_s=1.0)
    config = config.replace("replay", min_replay_steps=50, actors_wait=True)
    config = config.replace("dmpo", policy_hidden=(16, 16), critic_hidden=(16, 16), num_atoms=11, num_samples=4,
                            encoder_channels=(8,), encoder_res_blocks=1, encoder_embedding=32)
    summary = InlineRunner(config, tmp_path / agent, quiet=True).run()
    assert summary["env_steps"] >= 150 and summary["sgd_steps"] == summary["env_steps"] // 4

    rows = read_metrics(tmp_path / agent / "metrics.jsonl")
    train = [r for r in rows if r.get("eval") is False]
    evals = [r for r in rows if r.get("eval") is True]
    assert train and evals
    # the court reports experiment time and (privileged, eval-only) true forward speed
    assert all(r["experiment_time"] > 0 and "forward_speed_mean" in r for r in train)
    episodes = list(EpisodeStore(tmp_path / agent / "episodes").load_all())
    assert len(episodes) == len(train) + len(evals)
    assert set(episodes[0].observations) == OBS_KEYS[agent]
    assert episodes[0].actions.shape[1] == 20
    report = summarize([e for e in episodes if e.info["eval"]])
    assert {"forward_speed_mean", "falls"} <= set(report)
