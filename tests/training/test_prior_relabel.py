"""Relabelling real simulated OP3 episodes: the env's own rewards recomputed exactly from what the episode file
keeps, a changed reward recomputed as the env would have paid it, older files relabelled from their observation,
and the fit of one agent's episodes to another agent's networks."""

import dataclasses
import json

import numpy as np
import pytest
from gymnasium import spaces

from wildwalk.actor import Actor
from wildwalk.builders import build_env
from wildwalk.config import RunConfig
from wildwalk.replay import EpisodeStore
from wildwalk.task.relabel import EXTRA_KEY, REWARD_INPUTS, inputs_from_proprio, relabel
from wildwalk.training.prior_data import PriorDataError, load_prior

STEPS = 60  # per episode: long enough for the velocity window and a fall or two under random actions
# A changed reward: velocity paid double, a fall penalty, sitting no longer paid for being upright, and the torso's
# roll and pitch rates charged.
CHANGED = {"w_velocity": 3.0, "fall_penalty": 1.0, "stance_gates_upright": True, "w_tilt_rate": 0.05}


class RandomPolicy:
    """Random joint targets about walk-ready from the actor's generator: the same actions for the same seed."""

    def update(self, version, params):
        pass

    def act(self, obs, rng, deterministic=False):
        return rng.uniform(-0.4, 0.4, 20).astype(np.float32)


def blind(**task) -> RunConfig:
    config = RunConfig().replace("train", agent="blind").replace("task", max_episode_steps=STEPS, **task)
    return config.replace("dmpo", n_step=1)  # one-step replay: a sampled reward is one stored reward


def collect(config: RunConfig, seed: int = 3, episodes: int = 2):
    """Episodes of a real simulated OP3 (reset-free: the second one starts after the stand-up and turn)."""
    env = build_env(config, seed=seed)
    try:
        actor = Actor(env, RandomPolicy(), None, seed=seed)
        return [actor.run_episode() for _ in range(episodes)], env.observation_space, env.action_space
    finally:
        env.close()


@pytest.fixture(scope="module")
def sim_episodes():
    """The same robot, seed and actions under the default reward and under the changed one."""
    default, obs_space, act_space = collect(blind())
    changed, _, _ = collect(blind(**CHANGED))
    return default, changed, obs_space, act_space


def stored_run(root, config: RunConfig, episodes, keep_inputs=True):
    """An earlier run on disk; ``keep_inputs=False`` writes the files as wildwalk did before it kept the reward's
    inputs (no extras)."""
    root.mkdir(parents=True)
    config.save(root / "config.json")
    store = EpisodeStore(root / "episodes")
    for episode in episodes:
        store.write(episode if keep_inputs else dataclasses.replace(episode, extras={}))
    return root


def test_relabelling_a_stored_sim_episode_reproduces_the_envs_own_rewards_exactly(tmp_path, sim_episodes):
    default, _, _, _ = sim_episodes
    store = EpisodeStore(tmp_path)
    for episode in default:
        loaded = store.load(store.write(episode))
        inputs = loaded.extras[EXTRA_KEY]
        assert inputs.shape == (len(loaded), len(REWARD_INPUTS)) and inputs.dtype == np.float64
        np.testing.assert_array_equal(relabel(inputs, blind().task), loaded.rewards)  # bit for bit
        # the terminated column is the episode's own termination
        np.testing.assert_array_equal(inputs[:, 4] == 1.0, loaded.discounts == 0.0)
        # an older file has only the observation: the same rewards up to float32 rounding
        approx = inputs_from_proprio(loaded.observations["proprio"], loaded.discounts, history_length=5)
        np.testing.assert_allclose(approx, inputs, atol=1e-5)
        np.testing.assert_allclose(relabel(approx, blind().task), loaded.rewards, atol=1e-5)
    assert sum(bool(e.info["terminated"]) for e in default) >= 1  # a fall was relabelled too


def test_files_from_before_the_tilt_rate_was_stored_relabel_only_without_its_penalty(sim_episodes):
    """Six-column reward inputs (written before ``tilt_rate`` was stored) pay as before while the penalty is off,
    and are refused, by name, when it is on (their rate is unknown; the proprio path knows it)."""
    default, _, _, _ = sim_episodes
    episode = default[0]
    old = episode.extras[EXTRA_KEY][:, :6]
    np.testing.assert_array_equal(relabel(old, blind().task), episode.rewards)
    with pytest.raises(ValueError, match="w_tilt_rate 0.05"):
        relabel(old, blind(w_tilt_rate=0.05).task)
    rates = episode.extras[EXTRA_KEY][:, 6]
    assert np.all(rates >= 0) and rates.max() > 0.1  # random actions rock the torso: the column is measured


def test_a_changed_reward_is_recomputed_as_the_env_pays_it(sim_episodes):
    default, changed, _, _ = sim_episodes
    for old, new in zip(default, changed, strict=True):
        # same seed and actions, another reward: the robot did exactly the same ...
        np.testing.assert_array_equal(old.observations["proprio"], new.observations["proprio"])
        np.testing.assert_array_equal(old.extras[EXTRA_KEY], new.extras[EXTRA_KEY])
        # ... and the old episode relabelled for the changed reward is what the env paid under it
        np.testing.assert_array_equal(relabel(old.extras[EXTRA_KEY], blind(**CHANGED).task), new.rewards)
    assert not all(np.array_equal(o.rewards, n.rewards) for o, n in zip(default, changed))


@pytest.mark.parametrize("keep_inputs", [True, False])
def test_prior_episodes_enter_replay_with_this_runs_reward_and_say_so(tmp_path, sim_episodes, keep_inputs):
    default, changed, obs_space, act_space = sim_episodes
    prior = stored_run(tmp_path / "old", blind(), default, keep_inputs)
    config = blind(**CHANGED).replace("replay", prior_episodes=(str(prior),))
    loaded = load_prior(config, obs_space, act_space, own_episodes=tmp_path / "new" / "episodes")
    steps = sum(len(e) for e in default)
    assert loaded.replay.num_steps == steps and loaded.replay.total_episodes_inserted == len(default)
    # every reward in the prior replay is the changed reward the env paid, none of the old ones that differ
    paid = np.concatenate([e.rewards for e in changed])
    old_only = set(np.concatenate([e.rewards for e in default]).tolist()) - set(paid.tolist())
    sampled = loaded.replay.sample(512).reward
    assert old_only and not set(sampled.tolist()) & old_only
    if keep_inputs:
        assert set(sampled.tolist()) <= set(paid.tolist())
    (source,) = loaded.provenance["sources"]
    assert source["rewards"] == ({"exact": 2, "proprio": 0, "stored": 0} if keep_inputs
                                 else {"exact": 0, "proprio": 2, "stored": 0})
    assert source["reward_changes"] == {"w_velocity": [1.5, 3.0], "fall_penalty": [0.0, 1.0],
                                        "stance_gates_upright": [False, True], "w_tilt_rate": [0.0, 0.05]}
    assert source["reward_per_step_relabelled"] == pytest.approx(float(np.mean(paid)), abs=1e-5)
    assert loaded.provenance["reward"]["w_velocity"] == 3.0
    json.dumps(loaded.provenance)  # it goes to prior.json as it is


def vision_space(obs_space):
    return spaces.Dict({"proprio": obs_space["proprio"],
                        "pixels": spaces.Box(0, 255, (2, 64, 64, 3), np.uint8)})


def test_a_blind_run_uses_a_vision_runs_episodes_but_a_vision_run_cannot_use_a_blind_runs(tmp_path, sim_episodes):
    default, _, obs_space, act_space = sim_episodes
    seen = [dataclasses.replace(e, observations={**e.observations,
                                                 "pixels": np.zeros((len(e) + 1, 2, 64, 64, 3), np.uint8)})
            for e in default]
    vision_run = stored_run(tmp_path / "vision", blind().replace("train", agent="vision"), seen)
    loaded = load_prior(blind().replace("replay", prior_episodes=(str(vision_run),)), obs_space, act_space,
                        own_episodes=tmp_path / "x")
    assert loaded.provenance["sources"][0]["dropped_observation_keys"] == ["pixels"]
    assert set(loaded.replay.sample(4).observation) == {"proprio"}

    blind_run = stored_run(tmp_path / "blind", blind(), default)
    vision = blind().replace("train", agent="vision").replace("replay", prior_episodes=(str(blind_run),))
    with pytest.raises(PriorDataError, match=r"ep-0000000000-\w+\.npz has observation keys \['proprio'\] and lacks "
                                             r"\['pixels'\]: this run's vision agent needs camera frames"):
        load_prior(vision, vision_space(obs_space), act_space, own_episodes=tmp_path / "x")


def test_prior_episodes_measured_over_another_heading_window_are_refused(tmp_path, sim_episodes):
    default, _, obs_space, act_space = sim_episodes
    prior = stored_run(tmp_path / "old", blind(heading_window_s=1.0), default)
    config = blind().replace("replay", prior_episodes=(str(prior),))
    with pytest.raises(PriorDataError, match=r"task\.heading_window_s=1\.0 .* this run uses 0\.5"):
        load_prior(config, obs_space, act_space, own_episodes=tmp_path / "x")


def test_reward_inputs_that_do_not_fit_are_refused_naming_the_file(tmp_path, sim_episodes):
    default, _, obs_space, act_space = sim_episodes
    broken = dataclasses.replace(default[0], extras={EXTRA_KEY: np.full((len(default[0]), 6), np.nan)})
    prior = stored_run(tmp_path / "old", blind(), [broken])
    with pytest.raises(PriorDataError, match=r"ep-0000000000-\w+\.npz: its reward cannot be recomputed: .*non-finite"):
        load_prior(blind().replace("replay", prior_episodes=(str(prior),)), obs_space, act_space,
                   own_episodes=tmp_path / "x")


def test_a_resume_with_a_changed_reward_replays_the_runs_own_episodes_as_the_reward_now_pays(tmp_path, sim_episodes):
    """--resume --task-fall-penalty X (or any reward setting) must not leave the old rewards in replay beside the new
    ones: the run's own episodes are recomputed from their reward inputs, exactly, on every resume."""
    import warnings

    from wildwalk.training.inline import InlineRunner

    default, changed, _, _ = sim_episodes
    run = stored_run(tmp_path / "run", blind(), default)

    def replayed(config):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # no checkpoint yet: a fresh learner, said by a warning
            runner = InlineRunner(config, run, resume=True, quiet=True)
        batch = runner.replay.sample(4000)
        return runner._relabelled_on_resume, set(np.round(batch.reward, 5))

    count, rewards = replayed(blind())
    assert count == 0 and rewards <= set(np.round(np.concatenate([e.rewards for e in default]), 5))
    count, rewards = replayed(blind(**CHANGED))
    wanted = set(np.round(np.concatenate([e.rewards for e in changed]), 5))
    assert count == len(default) and rewards <= wanted and len(rewards) > 10
