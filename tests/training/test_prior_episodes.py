"""Runs that start from the episodes (``--prior-episodes``) or the networks (``--init-from``) of earlier runs, on a
fast Gymnasium env: the prior data is read-only and kept apart from the run's own, what was used is recorded, bad
prior data is refused naming the file, and deleting the prior run afterwards costs only its re-loading on resume."""

import argparse
import hashlib
import json
import shutil
from pathlib import Path

import jax
import numpy as np
import pytest

from wildwalk.actor import Actor
from wildwalk.builders import build_env
from wildwalk.config import RunConfig
from wildwalk.errors import WildwalkError
from wildwalk.eval.prior_section import prior_html
from wildwalk.replay import EpisodeStore
from wildwalk.training.checkpoint import CheckpointDir
from wildwalk.training.inline import InlineRunner
from wildwalk.training.metrics import read_metrics
from wildwalk.training.prior_data import PriorDataError, load_prior, read_record
from wildwalk.types import Episode


def tiny_config(steps=400, **train):
    config = RunConfig().replace("train", env="gym:Pendulum-v1", steps=steps, eval_every_steps=0, log_every_s=0.5,
                                 **train)
    config = config.replace("replay", min_replay_steps=100, compress_episodes=False)
    return config.replace("dmpo", policy_hidden=(16, 16), critic_hidden=(16, 16), num_atoms=11, num_samples=4)


class RandomPolicy:
    """Uniform random actions in [-1, 1]: the data an earlier run's first episodes are made of."""

    def update(self, version, params):
        pass

    def act(self, obs, rng, deterministic=False):
        return rng.uniform(-1, 1, 1)


def earlier_run(root: Path, train=3, evaluations=1, invalid=1, seed=7) -> Path:
    """An earlier run as it lies on disk: config.json and episodes/ with training, evaluation and sensor-fault
    flagged episodes of a real Pendulum env."""
    root.mkdir(parents=True)
    tiny_config().save(root / "config.json")
    store = EpisodeStore(root / "episodes", compress=False)
    actor = Actor(build_env(tiny_config(), seed), RandomPolicy(), None, actor_id="old", seed=seed)
    for kind in ["train"] * train + ["eval"] * evaluations + ["invalid"] * invalid:
        episode = actor.run_episode()
        episode.info.update(eval=kind == "eval", invalid=kind == "invalid")
        store.write(episode)
    return root


def digest(directory: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(directory.iterdir())}


def gym_spaces():
    env = build_env(tiny_config(), seed=0)
    return env.observation_space, env.action_space


def test_a_run_learns_from_prior_episodes_kept_apart_and_survives_their_deletion(tmp_path, capsys):
    prior = earlier_run(tmp_path / "old")
    before = digest(prior / "episodes")
    run_dir = tmp_path / "new"
    runner = InlineRunner(tiny_config().replace("replay", prior_episodes=(str(prior),), prior_fraction=0.25),
                          run_dir, quiet=True)
    # the three training episodes only: the evaluation and the sensor-fault episode are skipped
    assert runner.prior.total_episodes_inserted == 3 and runner.prior.num_steps == 600
    untouched = json.dumps(runner.prior.rng_state())
    summary = runner.run()
    assert json.dumps(runner.prior.rng_state()) != untouched  # the learner's batches did draw from the prior replay
    assert summary["env_steps"] >= 400 and summary["sgd_steps"] == summary["env_steps"] // 4

    # the prior replay never received the new run's episodes, and the new run's episodes/ holds only its own
    assert runner.prior.total_episodes_inserted == 3 and runner.replay.total_episodes_inserted == summary["episodes"]
    own = list(EpisodeStore(run_dir / "episodes").load_all())
    assert len(own) == summary["episodes"] and all(not str(e.info["actor"]).startswith("old") for e in own)
    assert digest(prior / "episodes") == before  # read-only: not a byte changed, nothing added or removed

    # provenance: config.json names the data, prior.json says how much and with which reward
    saved = RunConfig.load(run_dir / "config.json")
    assert saved.replay.prior_episodes == (str(prior.resolve()),) and saved.replay.prior_fraction == 0.25
    (entry,) = read_record(run_dir)
    (source,) = entry["sources"]
    assert source["episodes"] == 3 and source["steps"] == 600 and source["rewards"]["stored"] == 3
    assert source["skipped"] == {"eval": 1, "invalid": 1, "empty": 0, "over_capacity": 0}
    assert entry["reward"] == "gym:Pendulum-v1's own reward" and entry["init_from"] is None
    section = prior_html(run_dir)  # the report's "Prior data" section
    assert "<h2>Prior data</h2>" in section and f"<code>{prior.resolve()}</code>" in section
    assert "<td>3</td><td>600</td><td>stored 3</td><td>same reward</td>" in section and "eval 1, invalid 1" in section
    assert prior_html(tmp_path) == ""  # a run that started from nothing has no such section
    learner_rows = [r for r in read_metrics(run_dir / "metrics.jsonl") if r.get("learner")]
    assert learner_rows and all(r["prior_replay_steps"] == 600 for r in learner_rows)
    state, _ = CheckpointDir(run_dir / "checkpoints").load_latest()
    assert "prior_replay_rng" in state

    # The prior run deleted: evaluating the new run needs nothing of it ...
    shutil.rmtree(prior)
    from wildwalk.cli import main

    assert main(["eval", "--run-dir", str(run_dir), "--episodes", "1", "--json"]) == 0
    capsys.readouterr()
    # ... re-loading it on --resume is what breaks, and it says so and how to go on
    with pytest.raises(PriorDataError, match=r"--resume: prior episodes .*old \(replay.prior_episodes in config\.json\)"
                                             r": does not exist\. This run's own episodes and checkpoints are intact"
                                             r".*--prior-episodes ''"):
        InlineRunner(saved, run_dir, resume=True, quiet=True)
    assert len(list(EpisodeStore(run_dir / "episodes").load_all())) == len(own)
    from wildwalk.commands import train as train_command

    parser = argparse.ArgumentParser()
    train_command.add_arguments(parser)
    args = parser.parse_args(["--run-dir", str(run_dir), "--resume", "--prior-episodes", ""])
    resumed = InlineRunner(train_command.resolve_config(args), run_dir, resume=True, quiet=True)
    assert resumed.prior is None and resumed.limiter.env_steps == summary["env_steps"]
    assert resumed.limiter.sgd_steps == summary["sgd_steps"]
    resumed.metrics.close()


def write(directory: Path, episode: Episode) -> Path:
    return EpisodeStore(directory, compress=False).write(episode)


def pendulum_like(actions_dim=1, key="proprio", width=3, length=10, **info) -> Episode:
    return Episode(observations={key: np.zeros((length + 1, width), np.float32)},
                   actions=np.zeros((length, actions_dim), np.float32), rewards=np.zeros(length, np.float32),
                   discounts=np.ones(length, np.float32), info={"episode_id": "x", **info})


@pytest.mark.parametrize("make, problem", [
    (lambda d: d / "nowhere", "does not exist"),
    (lambda d: (d / "empty").mkdir() or d / "empty", "holds no episode files"),
    (lambda d: write(d / "a", pendulum_like(actions_dim=2)).parent,
     r"ep-0000000000-\w+\.npz does not fit this run: actions have 2 dimensions, this run expects 1"),
    (lambda d: write(d / "k", pendulum_like(key="state")).parent,
     r"ep-0000000000-\w+\.npz has observation keys \['state'\] and lacks \['proprio'\]"),
    (lambda d: write(d / "w", pendulum_like(width=4)).parent,
     r"ep-0000000000-\w+\.npz: observation 'proprio' is \(4,\) float32 per step, this run's networks take \(3,\)"),
    (lambda d: write(d / "e", pendulum_like(eval=True)).parent,
     r"no prior episode could be used \(skipped per source: .*'eval': 1"),
])
def test_prior_data_that_does_not_fit_is_refused_naming_the_file(tmp_path, make, problem):
    config = tiny_config().replace("replay", prior_episodes=(str(make(tmp_path)),))
    with pytest.raises(PriorDataError, match=problem):
        load_prior(config, *gym_spaces(), own_episodes=tmp_path / "run" / "episodes")


def test_a_damaged_prior_file_stops_the_run_before_it_writes_an_episode(tmp_path):
    prior = earlier_run(tmp_path / "old", train=2, evaluations=0, invalid=0)
    damaged = EpisodeStore(prior / "episodes").paths()[1]
    damaged.write_bytes(damaged.read_bytes()[:200])
    before = digest(prior / "episodes")
    config = tiny_config().replace("replay", prior_episodes=(str(prior),))
    with pytest.raises(PriorDataError, match=f"prior episode file {damaged} is unreadable"):
        InlineRunner(config, tmp_path / "new", quiet=True)
    assert not list((tmp_path / "new" / "episodes").iterdir()) and digest(prior / "episodes") == before

    # the run's own episodes, another env's episodes, or one directory twice are refused before anything is read
    own = tiny_config().replace("replay", prior_episodes=(str(prior),))
    with pytest.raises(PriorDataError, match="this run's own episodes"):
        load_prior(own, *gym_spaces(), own_episodes=prior / "episodes")
    twice = tiny_config().replace("replay", prior_episodes=(str(prior), str(prior / "episodes")))
    with pytest.raises(PriorDataError, match="given twice"):
        load_prior(twice, *gym_spaces(), own_episodes=tmp_path / "x")
    other = tiny_config().replace("train", env="gym:MountainCarContinuous-v0")
    other.save(prior / "config.json")
    with pytest.raises(PriorDataError, match="come from env 'gym:MountainCarContinuous-v0'.*trains on "
                                             "'gym:Pendulum-v1'"):
        load_prior(config, *gym_spaces(), own_episodes=tmp_path / "x")


def test_init_from_starts_the_networks_of_a_new_run_from_another_runs_checkpoint(tmp_path):
    source = InlineRunner(tiny_config(seed=5), tmp_path / "source", quiet=True)
    source.checkpoint()
    source.metrics.close()
    _, wanted = source.agent.learner.get_weights()

    fresh = InlineRunner(tiny_config(), tmp_path / "fresh", quiet=True)
    tuned = InlineRunner(tiny_config(init_from=str(tmp_path / "source")), tmp_path / "tuned", quiet=True)
    for runner in (fresh, tuned):
        runner.metrics.close()
    _, fresh_weights = fresh.agent.learner.get_weights()
    version, tuned_weights = tuned.agent.learner.get_weights()
    leaves = jax.tree.leaves
    assert all(np.array_equal(a, b) for a, b in zip(leaves(tuned_weights), leaves(wanted), strict=True))
    assert not all(np.array_equal(a, b) for a, b in zip(leaves(fresh_weights), leaves(wanted), strict=True))
    assert version == 0 and tuned.limiter.env_steps == 0  # a new run: its own counts start at zero
    (entry,) = read_record(tmp_path / "tuned")
    assert entry["init_from"]["checkpoint"].endswith("ckpt-0000000000.msgpack") and entry["sources"] == []

    with pytest.raises(WildwalkError, match="does not fit this run's networks"):
        InlineRunner(tiny_config(init_from=str(tmp_path / "source")).replace("dmpo", policy_hidden=(8, 8)),
                     tmp_path / "other", quiet=True)
    with pytest.raises(WildwalkError, match="--init-from .*nothing: no such run directory"):
        InlineRunner(tiny_config(init_from=str(tmp_path / "nothing")), tmp_path / "none", quiet=True)
