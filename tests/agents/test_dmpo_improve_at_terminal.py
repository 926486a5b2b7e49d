"""``improve_at_terminal=False``: the policy is not improved at terminal bootstrap states (discount 0).

A fallen robot's o' is never a state the critic was fitted at, so with the option on nothing that happens there
may reach any loss: not the E-step's scores, not the M-step's fit, not the KLs. With it off (Acme's MPO) the
same change must show, or the test below could not tell the two apart.
"""

from __future__ import annotations

import jax
import numpy as np

from wildwalk.agents.dmpo import DMPOAgent
from wildwalk.agents.dmpo import losses as L
from wildwalk.agents.dmpo.learner import dmpo_losses

from tests.agents.test_dmpo_learner_wiring import ACTIONS, CONFIG, SPACE, make_batch


def _losses_with_terminal_states_changed(config):
    agent = DMPOAgent(config, SPACE, ACTIONS, seed=0)
    state = agent.learner.state
    target = agent.networks.init(jax.random.PRNGKey(7))
    batch = make_batch()
    terminal = np.asarray(batch.discount) == 0
    assert terminal.any() and not terminal.all()
    rng = np.random.default_rng(3)
    changed_next = {
        "pixels": np.where(terminal[:, None, None, None], rng.integers(0, 256, batch.next_observation["pixels"].shape,
                                                                       dtype=np.uint8),
                           batch.next_observation["pixels"]),
        "proprio": np.where(terminal[:, None], 10.0 * rng.standard_normal(batch.next_observation["proprio"].shape),
                            batch.next_observation["proprio"]).astype(np.float32),
    }
    changed = batch._replace(next_observation=changed_next)
    key = jax.random.PRNGKey(11)
    out = []
    for b in (batch, changed):
        losses, metrics, _ = dmpo_losses(agent.networks, config, state.params, state.duals, target, b, key)
        out.append(({k: float(v) for k, v in losses.items()},
                    {k: np.asarray(metrics[k]) for k in ("kl_nonparametric", "kl_mean", "kl_std", "policy_loss")}))
    return out, float(np.mean(terminal))


def test_without_improvement_at_terminals_nothing_at_a_fallen_state_reaches_any_loss():
    (losses, metrics), (changed_losses, changed_metrics) = _losses_with_terminal_states_changed(
        CONFIG.replace(improve_at_terminal=False))[0]
    for name in losses:
        np.testing.assert_allclose(changed_losses[name], losses[name], rtol=1e-6, err_msg=name)
    for name in metrics:
        np.testing.assert_allclose(changed_metrics[name], metrics[name], rtol=1e-6, err_msg=name)


def test_by_default_the_policy_is_improved_at_terminal_states_too():
    (losses, metrics), (changed_losses, changed_metrics) = _losses_with_terminal_states_changed(CONFIG)[0]
    assert abs(changed_losses["policy"] - losses["policy"]) > 1e-4
    assert abs(changed_losses["dual"] - losses["dual"]) > 1e-4
    np.testing.assert_allclose(changed_losses["critic"], losses["critic"], rtol=1e-6)  # discount 0: no bootstrap


def test_the_masked_mean_is_the_mean_over_the_kept_states_and_zero_over_none():
    rng = np.random.default_rng(0)
    x = rng.standard_normal((5, 6)).astype(np.float32)  # (N, B): states on the last axis
    mask = np.array([1, 0, 1, 1, 0, 1], np.float32)
    np.testing.assert_allclose(L.state_mean(x, mask), x[:, mask == 1].mean(axis=-1), rtol=1e-6)
    y = rng.standard_normal((6, 3)).astype(np.float32)  # (B, A): states first
    np.testing.assert_allclose(L.state_mean(y, mask, axis=0), y[mask == 1].mean(axis=0), rtol=1e-6)
    np.testing.assert_allclose(L.state_mean(y, np.zeros(6, np.float32), axis=0), np.zeros(3))
    np.testing.assert_allclose(L.state_mean(x, None), x.mean(axis=-1), rtol=1e-6)
