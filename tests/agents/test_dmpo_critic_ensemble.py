"""The pessimistic critic ensemble (``num_critics`` > 1, REDQ / TD3's clipped double Q) against a reference that
calls each member as a plain critic of its own.

A bug here trains without an error: members that share one initialisation make the minimum a no-op, a maximum
in place of the minimum makes the critic more optimistic than a single one, a minimum in the E-step's scores
turns the policy timid, and a member left out of the loss never learns. Each of those changes the losses below.
"""

from __future__ import annotations

from pathlib import Path

import jax
import numpy as np
import pytest

from wildwalk.agents.dmpo import DMPOAgent
from wildwalk.agents.dmpo.learner import dmpo_losses, lower_valued
from wildwalk.agents.dmpo.networks import CategoricalCritic
from wildwalk.config import RunConfig
from wildwalk.errors import ConfigError, WildwalkError
from wildwalk.training.checkpoint import check_resume_config

from tests.agents.test_dmpo_learner_wiring import ACTIONS, CONFIG, SPACE, _project, _softmax, _softplus, make_batch

ENSEMBLE = CONFIG.replace(num_critics=3, critic_min_over=3, critic_layer_norm=True)


def member(params: dict, i: int) -> dict:
    """Member ``i`` of an ensemble's stacked critic parameters, as a lone CategoricalCritic's variables."""
    return {"params": jax.tree.map(lambda x: x[i], params["params"]["members"])}


@pytest.fixture(scope="module")
def setup():
    """An ensemble whose members differ (own initialisations, scaled apart so that the lowest-valued member
    changes from action to action), online parameters unlike the target's."""
    agent = DMPOAgent(ENSEMBLE, SPACE, ACTIONS, seed=0)
    state = agent.learner.state
    target = agent.networks.init(jax.random.PRNGKey(7))
    scale = np.array([3.0, 5.0, 4.0], np.float32)
    spread = lambda critic: jax.tree.map(lambda x: x * scale.reshape(-1, *[1] * (x.ndim - 1)), critic)  # noqa: E731
    target = {**target, "critic": spread(target["critic"])}
    params = {**state.params, "critic": spread(state.params["critic"])}
    return agent.networks, state._replace(params=params, target_params=target), make_batch()


def reference(networks, config, params, duals, target_params, batch, key, subset=None):
    """Critic and dual losses with each member called alone: the bootstrap per (sample, state) from the member of
    lowest expected value, the target one for all members, their cross-entropies summed; the E-step scored with
    the members' mean."""
    enc, pol = networks.encoder, networks.policy
    lone = CategoricalCritic(config.num_atoms, tuple(config.critic_hidden), config.critic_layer_norm)
    z = np.asarray(networks.support, np.float64)
    online_next = enc.apply(params["encoder"], batch.next_observation)
    t_mean, t_std = pol.apply(target_params["policy"], online_next)
    key, _ = jax.random.split(key)  # the ensemble's draw of members comes first; the samples use what remains
    actions = t_mean + t_std * jax.random.normal(key, (config.num_samples, *t_mean.shape))
    target_features = enc.apply(target_params["encoder"], batch.next_observation)
    probs = np.stack([_softmax(np.asarray(lone.apply(member(target_params["critic"], i), target_features, actions),
                                          np.float64), -1) for i in range(config.num_critics)])  # (C, N, B, K)
    values = np.sum(probs * z, axis=-1)  # (C, N, B)
    subset = list(range(config.num_critics)) if subset is None else list(subset)
    lowest = np.asarray(subset)[values[subset].argmin(0)]
    chosen = np.empty(probs.shape[1:])
    for n in range(values.shape[1]):
        for b in range(values.shape[2]):
            chosen[n, b] = probs[lowest[n, b], n, b]
    atoms = batch.reward[:, None].astype(np.float64) + batch.discount[:, None].astype(np.float64) * z[None]
    target = _project(atoms, chosen.mean(0), z)
    features = enc.apply(params["encoder"], batch.observation)
    critic = 0.0
    for i in range(config.num_critics):
        logits = np.asarray(lone.apply(member(params["critic"], i), features, batch.action), np.float64)
        log_p = logits - np.log(np.exp(logits).sum(-1, keepdims=True))
        critic += np.mean(-np.sum(target * log_p, axis=-1))

    scores = values.mean(0)  # (N, B)
    eta = _softplus(duals["temperature"])
    m = (scores / eta).max(0)
    dual_q = eta * (config.epsilon + np.mean(m + np.log(np.exp(scores / eta - m).mean(0))))
    return critic, dual_q, values, lowest


def test_the_bootstrap_takes_the_lowest_member_and_the_e_step_their_mean(setup):
    networks, state, batch = setup
    key = jax.random.PRNGKey(3)
    config = ENSEMBLE.replace(action_penalization=False)  # the dual loss is then the return objective's alone
    got, metrics, _ = dmpo_losses(networks, config, state.params, state.duals, state.target_params, batch, key)
    critic, dual_q, values, lowest = reference(networks, config, state.params, state.duals, state.target_params,
                                              batch, key)
    # Preconditions: the members disagree, and no one member is the lowest everywhere (else "the lowest member"
    # and "member 0" or "the lowest on average" could not be told apart).
    assert np.min(values.max(0) - values.min(0)) > 1e-3
    assert len(np.unique(lowest)) >= 2
    assert float(got["critic"]) == pytest.approx(critic, rel=1e-5)
    assert float(got["dual"]) == pytest.approx(dual_q, rel=1e-5)
    assert float(metrics["critic_loss"]) == pytest.approx(critic / config.num_critics, rel=1e-5)
    assert float(metrics["q_member_spread"]) > 0.0


def test_members_start_apart_and_each_learns():
    agent = DMPOAgent(ENSEMBLE, SPACE, ACTIONS, seed=0)
    before = jax.tree.map(np.array, agent.learner.state.params["critic"])  # the step donates the state's buffers
    first = [np.asarray(member(before, i)["params"]["first_features"]["kernel"]) for i in range(3)]
    assert not np.allclose(first[0], first[1]) and not np.allclose(first[1], first[2])
    agent.learner.step(make_batch())
    after = agent.learner.state.params["critic"]
    for i in range(3):
        moved = [np.any(np.asarray(a) != np.asarray(b)) for a, b in zip(jax.tree.leaves(member(after, i)),
                                                                         jax.tree.leaves(member(before, i)))]
        assert all(moved), f"member {i}: some parameters got no update"


def test_lower_valued_keeps_whole_distributions():
    probs = np.array([[[0.7, 0.2, 0.1], [0.1, 0.1, 0.8]],
                      [[0.1, 0.8, 0.1], [0.6, 0.3, 0.1]]], np.float32)  # (M=2, B=2, K=3)
    values = np.sum(probs * np.array([-1.0, 0.0, 1.0]), axis=-1)  # member 0: -0.6, 0.7; member 1: 0.0, -0.5
    np.testing.assert_array_equal(np.asarray(lower_valued(probs, values)), np.stack([probs[0, 0], probs[1, 1]]))


def test_a_drawn_pair_of_three_is_one_of_the_pairs_and_changes_from_step_to_step(setup):
    """critic_min_over 2 of 3 (REDQ's in-target minimisation): each step's critic loss is that of the minimum over
    one pair of members, and over steps more than one pair is drawn."""
    networks, state, batch = setup
    config = ENSEMBLE.replace(critic_min_over=2, action_penalization=False)
    pairs = [(0, 1), (0, 2), (1, 2)]
    drawn = set()
    for k in range(8):
        key = jax.random.PRNGKey(k)
        got = float(dmpo_losses(networks, config, state.params, state.duals, state.target_params, batch, key)[0][
            "critic"])
        by_pair = [reference(networks, config, state.params, state.duals, state.target_params, batch, key, pair)[0]
                   for pair in pairs]
        assert len({round(x, 4) for x in by_pair}) == 3, "precondition: the pairs' targets differ"
        match = [i for i, want in enumerate(by_pair) if want == pytest.approx(got, rel=1e-5)]
        assert len(match) == 1, f"key {k}: the loss {got} is no pair's ({by_pair})"
        drawn.add(match[0])
    assert len(drawn) >= 2, "the pair should change from step to step"


def test_the_mean_value_reader_averages_the_members(setup):
    networks, state, batch = setup
    lone = CategoricalCritic(ENSEMBLE.num_atoms, tuple(ENSEMBLE.critic_hidden), True)
    features = networks.encoder.apply(state.params["encoder"], batch.observation)
    each = [np.sum(_softmax(np.asarray(lone.apply(member(state.params["critic"], i), features, batch.action),
                                       np.float64), -1) * networks.support, -1) for i in range(3)]
    np.testing.assert_allclose(np.asarray(networks.critic_value(state.params["critic"], features, batch.action)),
                               np.mean(each, axis=0), rtol=1e-5, atol=1e-6)


def test_a_single_critic_checkpoint_does_not_load_into_an_ensemble_and_resume_keeps_the_count(tmp_path):
    single = DMPOAgent(CONFIG.replace(critic_layer_norm=True), SPACE, ACTIONS, seed=0).learner
    ensemble = DMPOAgent(ENSEMBLE, SPACE, ACTIONS, seed=0).learner
    with pytest.raises(ValueError):
        ensemble.load_state_dict(single.state_dict())
    saved = RunConfig.from_dict({"dmpo": {"num_critics": 1}})
    with pytest.raises(WildwalkError, match="num_critics"):
        check_resume_config(saved, RunConfig.from_dict({"dmpo": {"num_critics": 2}}), Path(tmp_path))
    check_resume_config(saved, RunConfig.from_dict({"dmpo": {"num_critics": 1, "critic_min_over": 1}}),
                        Path(tmp_path))  # the subset may change: it is not in the parameters' shapes


@pytest.mark.parametrize("changes, field", [
    ({"num_critics": 0}, "num_critics"),
    ({"num_critics": True}, "num_critics"),
    ({"num_critics": 2, "critic_min_over": 3}, "critic_min_over"),
    ({"critic_min_over": 0}, "critic_min_over"),
    ({"num_critics": 2, "critic_batch_renorm": True}, "num_critics"),
])
def test_bad_ensemble_settings_are_named(changes, field):
    with pytest.raises(ConfigError, match=field):
        CONFIG.replace(**changes)


def test_a_single_critic_has_no_members_axis():
    """The single critic's output keeps its (B, K) shape and parameters: a members axis there would broadcast the
    (B, K) target over it and still train."""
    agent = DMPOAgent(CONFIG, SPACE, ACTIONS, seed=0)
    features = agent.networks.encoder.apply(agent.learner.state.params["encoder"], make_batch().observation)
    logits = agent.networks.critic.apply(agent.learner.state.params["critic"], features, make_batch().action)
    assert logits.shape == (6, CONFIG.num_atoms) and agent.networks.num_critics == 1
    assert "members" not in agent.learner.state.params["critic"]["params"]


def test_the_mean_action_bootstrap_takes_the_lowest_member_too(setup):
    """With ``critic_bootstrap`` mean the target is the distribution of the member that values the target policy's
    mean action lowest, per state, and every member fits it."""
    networks, state, batch = setup
    config = ENSEMBLE.replace(critic_bootstrap="mean")
    key = jax.random.PRNGKey(5)
    got = float(dmpo_losses(networks, config, state.params, state.duals, state.target_params, batch, key)[0]["critic"])
    enc, pol = networks.encoder, networks.policy
    lone = CategoricalCritic(config.num_atoms, tuple(config.critic_hidden), config.critic_layer_norm)
    z = np.asarray(networks.support, np.float64)
    t_mean, _ = pol.apply(state.target_params["policy"], enc.apply(state.params["encoder"], batch.next_observation))
    target_features = enc.apply(state.target_params["encoder"], batch.next_observation)
    probs = np.stack([_softmax(np.asarray(lone.apply(member(state.target_params["critic"], i), target_features,
                                                     t_mean), np.float64), -1) for i in range(3)])  # (C, B, K)
    lowest = np.sum(probs * z, -1).argmin(0)
    assert len(np.unique(lowest)) >= 2  # precondition: the lowest member differs between states
    atoms = batch.reward[:, None].astype(np.float64) + batch.discount[:, None].astype(np.float64) * z[None]
    target = _project(atoms, probs[lowest, np.arange(len(lowest))], z)
    features = enc.apply(state.params["encoder"], batch.observation)
    want = 0.0
    for i in range(3):
        logits = np.asarray(lone.apply(member(state.params["critic"], i), features, batch.action), np.float64)
        want += np.mean(-np.sum(target * (logits - np.log(np.exp(logits).sum(-1, keepdims=True))), axis=-1))
    assert got == pytest.approx(want, rel=1e-5)
