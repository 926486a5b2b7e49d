"""DMPO's loss functions at the edges the learner reaches: duals driven far down, an E-step whose weights
underflow to zero, and sampled actions laid out (N, B, A) as the learner passes them. Small arrays, seconds.

Each test names the mutations of ``wildwalk/agents/dmpo/losses.py`` it fails on (``make mutation``).
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np

from wildwalk.agents.dmpo import losses as L


def test_a_dual_stays_strictly_positive_however_far_its_raw_value_is_driven_down():
    """softplus(raw) + ε > 0 for every raw value, not only above the learner's floor (``min_dual_param`` is a
    setting): a temperature of 0 or below would divide Q by zero or invert the E-step's preference. Mutation
    killed: ``+ ε`` → ``− ε`` (negative below raw ≈ −18.4)."""
    for raw in (-18.0, -30.0, -100.0, -1e4):
        dual = float(L.softplus_dual(jnp.asarray(raw, jnp.float32)))
        assert dual > 0.0 and math.isfinite(dual), (raw, dual)
    q = jnp.array([[0.0], [1.0]])
    weights, loss = L.temperature_dual_loss(q, 0.1, L.softplus_dual(jnp.asarray(-100.0)))
    np.testing.assert_allclose(weights[:, 0], [0.0, 1.0], atol=1e-6)  # the better action takes all the weight
    assert math.isfinite(float(loss))


def test_the_kl_of_a_fully_peaked_e_step_is_log_n_not_nan():
    """With Q differences large against the temperature, one sampled action takes all the weight and the others
    underflow to exactly 0: the realised KL to uniform is then log N (the largest it can be), and a logged NaN
    would hide it. Mutation killed: ``log(n · w + ε)`` → ``log(n · w − ε)`` (log of a negative number at w = 0)."""
    q = jnp.array([[0.0, 0.0], [1000.0, -1000.0], [0.0, 0.0], [0.0, 0.0]])  # (N=4, B=2)
    weights, _ = L.temperature_dual_loss(q, 0.1, jnp.asarray(1.0))
    assert float(jnp.min(weights)) == 0.0  # the underflow is real
    kl = float(L.nonparametric_kl(weights))
    # state 0: all weight on one sample (KL log 4); state 1: uniform over the other three (KL log 4/3)
    np.testing.assert_allclose(kl, (math.log(4) + math.log(4 / 3)) / 2, rtol=1e-5)


def test_the_action_penalty_is_per_sampled_action_in_the_learners_layout():
    """The learner passes sampled actions as (N, B, A) and adds the penalty's E-step weights to the task's,
    (N, B): the cost must be each sample's own distance outside [−1, 1]. Mutation killed: the norm taken over
    ``axis=+1`` (the batch) instead of ``−1`` (indistinguishable on 2-D input)."""
    actions = np.zeros((2, 3, 2), np.float32)  # N=2 samples, B=3 states, A=2
    actions[0, 1] = [1.5, 0.0]  # 0.5 past the upper end
    actions[1, 2] = [-3.0, 2.0]  # (2, 1) past the ends
    cost = np.asarray(L.action_penalty_cost(jnp.asarray(actions)))
    assert cost.shape == (2, 3)
    np.testing.assert_allclose(cost, [[0.0, -0.5, 0.0], [0.0, 0.0, -math.sqrt(5)]], rtol=1e-6)
