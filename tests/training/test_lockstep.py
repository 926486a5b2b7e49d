"""train.lockstep: two runs of one config and seed are the same run — the same episodes in the same order, the
same evaluations at the same env steps, the same learner at the end — and a stop part-way through a round still
stores every episode."""

import threading

import numpy as np
import pytest

from wildwalk.config import RunConfig
from wildwalk.errors import WildwalkError
from wildwalk.replay import EpisodeStore
from wildwalk.training.checkpoint import CheckpointDir
from wildwalk.training.inline import InlineRunner
from wildwalk.training.metrics import read_metrics


def lockstep_config(steps=1600, seed=3, lockstep=True):
    config = RunConfig().replace("train", env="gym:Pendulum-v1", steps=steps, actors=2, seed=seed, lockstep=lockstep,
                                 eval_every_steps=600, eval_episodes=1, log_every_s=0.5)
    # a ratio that is not a whole number and chunks of 8: each round ends with a remainder taken step by step
    config = config.replace("replay", min_replay_steps=300, sgd_per_env_step=0.3, compress_episodes=False)
    return config.replace("dmpo", policy_hidden=(16, 16), critic_hidden=(16, 16), num_atoms=11, num_samples=4,
                          steps_per_call=8)


def episodes_in_order(run_dir):
    """(actor, policy version, actions, rewards) of each training episode, in the order they were counted."""
    rows = [r for r in read_metrics(run_dir / "metrics.jsonl") if r.get("eval") is False]
    stored = {e.info["episode_id"]: e for e in EpisodeStore(run_dir / "episodes").load_all()}
    return [(r["actor"], r["policy_version"], stored[r["episode_id"]].actions, stored[r["episode_id"]].rewards)
            for r in rows]


def final_params(run_dir):
    state, _ = CheckpointDir(run_dir / "checkpoints").load_latest()
    leaves = []

    def walk(node):
        if isinstance(node, dict):
            for key in sorted(node):
                walk(node[key])
        elif isinstance(node, np.ndarray):
            leaves.append(node)

    walk(state["learner"])
    return state["counters"], leaves


def test_two_lockstep_runs_of_one_seed_are_the_same_run(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    for run_dir in (a, b):
        summary = InlineRunner(lockstep_config(), run_dir, quiet=True).run()
        assert summary["env_steps"] == 1600 and not summary["interrupted"]
        assert summary["sgd_steps"] == int(0.3 * 1600)  # the ratio exact at the end, as without lockstep

    ea, eb = episodes_in_order(a), episodes_in_order(b)
    assert len(ea) == len(eb) == 8  # 200-step episodes, 2 actors: 4 rounds
    # rounds: actor 0 then actor 1, both with the weights of the round's start
    assert [e[0] for e in ea] == [0, 1] * 4
    versions = [e[1] for e in ea]
    assert versions[0::2] == versions[1::2] and versions == [e[1] for e in eb]
    # the learner took every step a round entitled it to before the next round started (min replay: 300 steps)
    assert versions[0::2] == [0, int(0.3 * 400), int(0.3 * 800), int(0.3 * 1200)]
    for (_, _, actions_a, rewards_a), (_, _, actions_b, rewards_b) in zip(ea, eb):
        np.testing.assert_array_equal(actions_a, actions_b)
        np.testing.assert_array_equal(rewards_a, rewards_b)

    evals = [[(r["env_steps"], r["sgd_steps"], r["episode_return"]) for r in read_metrics(d / "metrics.jsonl")
              if r.get("eval") is True] for d in (a, b)]
    # evaluations at the first round boundary past each 600 env steps, of the weights at that boundary
    assert [e[:2] for e in evals[0]] == [(800, 240), (1200, 360)]
    assert evals[0] == evals[1]

    (counters_a, params_a), (counters_b, params_b) = final_params(a), final_params(b)
    assert counters_a == counters_b and len(params_a) == len(params_b) > 10
    for x, y in zip(params_a, params_b):
        np.testing.assert_array_equal(x, y)

    # another seed is another run: the comparison above can fail
    c = tmp_path / "c"
    InlineRunner(lockstep_config(seed=4), c, quiet=True).run()
    assert not np.array_equal(episodes_in_order(c)[0][2], ea[0][2])


def test_a_stop_part_way_through_a_round_keeps_every_episode(tmp_path):
    run_dir = tmp_path / "run"
    runner = InlineRunner(lockstep_config(steps=100_000), run_dir, quiet=True)

    def stop_mid_round():  # once the learner has had a few rounds, while the actors are inside one
        while not (runner.limiter.env_steps >= 800 and runner.rounds.open):
            if done.wait(0.005):
                return
        runner.stop()

    done = threading.Event()
    stopper = threading.Thread(target=stop_mid_round, daemon=True)
    stopper.start()
    try:
        summary = runner.run()
    finally:
        done.set()
        stopper.join()
    assert summary["interrupted"]
    train = [r for r in read_metrics(run_dir / "metrics.jsonl") if r.get("eval") is False]
    stored = [e for e in EpisodeStore(run_dir / "episodes").load_all() if not e.info.get("eval")]
    # every episode an actor ran (the round's truncated ones too) is on disk, counted and in the checkpoint
    assert len(stored) == len(train) >= 2
    state, _ = CheckpointDir(run_dir / "checkpoints").load_latest()
    assert state["counters"]["env_steps"] == sum(len(e) for e in stored) == summary["env_steps"]


def test_lockstep_is_refused_where_episodes_come_from_outside(tmp_path):
    with pytest.raises(WildwalkError, match="train.lockstep"):
        InlineRunner(lockstep_config(), tmp_path / "run", quiet=True, local_actors=0)
    assert not (tmp_path / "run").exists()


def test_lockstep_runs_of_the_simulated_op3_are_the_same_run(tmp_path):
    """The same on the real MuJoCo OP3, reset-free (stand-up resets), with mirrored batches: the simulator, the
    get-ups and the sensor noise are functions of the seed too."""
    config = RunConfig().replace("train", agent="blind", steps=240, actors=2, seed=5, lockstep=True,
                                 eval_every_steps=100, log_every_s=0.2)
    config = config.replace("task", max_episode_steps=60)
    config = config.replace("replay", min_replay_steps=50, sgd_per_env_step=1.0, compress_episodes=False)
    config = config.replace("dmpo", policy_hidden=(16, 16), critic_hidden=(16, 16), num_atoms=11, num_samples=4,
                            steps_per_call=8, mirror_probability=0.5)
    runs = [tmp_path / "a", tmp_path / "b"]
    for run_dir in runs:
        InlineRunner(config, run_dir, quiet=True).run()
    ea, eb = (episodes_in_order(d) for d in runs)
    assert len(ea) == len(eb) >= 4 and [e[:2] for e in ea] == [e[:2] for e in eb]
    for (_, _, actions_a, rewards_a), (_, _, actions_b, rewards_b) in zip(ea, eb):
        np.testing.assert_array_equal(actions_a, actions_b)
        np.testing.assert_array_equal(rewards_a, rewards_b)
    for x, y in zip(final_params(runs[0])[1], final_params(runs[1])[1]):
        np.testing.assert_array_equal(x, y)
