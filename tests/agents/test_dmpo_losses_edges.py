"""DMPO's loss functions at the edges the learner reaches: duals driven far down, an E-step whose weights
underflow to zero, and sampled actions laid out (N, B, A) as the learner passes them. Small arrays, seconds.

Each test names the mutations of ``wildwalk/agents/dmpo/losses.py`` it fails on (``make mutation``).
"""

from __future__ import annotations

import math

import jax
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
    # while a run's action reach is narrowed (train.action_reach_ramp) the box is [-reach, reach]
    narrowed = np.asarray(L.action_penalty_cost(jnp.asarray(actions), 0.5))
    np.testing.assert_allclose(narrowed, [[0.0, -1.0, 0.0], [0.0, 0.0, -math.hypot(2.5, 1.5)]], rtol=1e-6)


# --- the M-step's std half and the α duals, against an independent computation ------------------------------------
#
# A case the M-step tests of test_dmpo_losses.py do not reach: the weighted actions' spread differs from the online
# std (narrower on one dimension, wider on the other), N ≠ B, non-uniform weights, and a KL above its bound on one
# dimension and below it on the other. Expectations are written out from the Gaussian density and the Lagrangian
# of the constrained weighted maximum likelihood, not taken from the module.


def _mstep_case():
    rng = np.random.default_rng(7)
    n, b = 5, 3  # N ≠ B: a sum over the wrong axis changes the value
    target_mean = rng.normal(0.0, 0.3, (b, 2))
    target_std = rng.uniform(0.8, 1.2, (b, 2))
    raw = rng.uniform(0.2, 1.0, (n, b))
    weights = raw / raw.sum(axis=0, keepdims=True)  # an E-step's weights: each state's sum over N is 1
    z = rng.standard_normal((n, b, 2))
    z /= np.sqrt(np.sum(weights[..., None] * z**2, axis=0))  # weighted second moment 1 in every state
    # the weighted actions' spread about the target mean: 0.4 σ_t on dimension 0 (narrower), 2 σ_t on 1 (wider)
    actions = target_mean[None] + np.array([0.4, 2.0]) * target_std[None] * z
    online_mean = target_mean + np.array([0.5, 0.02])  # dimension 0's mean KL above its bound, 1's below
    online_std = target_std * np.array([1.6, 0.98])  # dimension 0's std KL above its bound, 1's below
    return dict(online_mean=online_mean, online_std=online_std, target_mean=target_mean, target_std=target_std,
                actions=actions, weights=weights)


def _np_log_normal(x, m, s):
    return -0.5 * ((x - m) / s) ** 2 - np.log(s) - 0.5 * np.log(2 * np.pi)


def _np_kl(m1, s1, m2, s2):  # KL(N(m1, s1²) || N(m2, s2²)), the textbook formula
    return np.log(s2 / s1) + (s1**2 + (m1 - m2) ** 2) / (2 * s2**2) - 0.5


EPS_MEAN, EPS_STD = 0.05, 0.02
ALPHA_MEAN, ALPHA_STD = np.array([0.7, 1.3]), np.array([2.0, 0.4])


def _call(c, alpha_mean=ALPHA_MEAN, alpha_std=ALPHA_STD, **override):
    a = {k: jnp.asarray(v, jnp.float32) for k, v in {**c, **override}.items()}
    return L.decoupled_mstep_loss(a["online_mean"], a["online_std"], a["target_mean"], a["target_std"], a["actions"],
                                  a["weights"], jnp.asarray(alpha_mean, jnp.float32),
                                  jnp.asarray(alpha_std, jnp.float32), EPS_MEAN, EPS_STD)


def test_the_mstep_loss_is_the_weighted_nll_of_both_halves_plus_each_multiplier_times_its_bound():
    """Value of the M-step's Lagrangian: the weighted NLL, per state summed over the N samples and averaged over
    the B states, of the mean half (online mean, target std) plus the std half (target mean, online std); the KL
    penalty α·KL and the dual α·(ε − KL) add up, in value, to α·ε. Mutations killed: the std half's sign
    (``- mean(sum(w·logp_std))`` → ``+``), ``w · logp_std`` → ``w / logp_std``, its sum over ``axis=1`` (the
    states) instead of 0 (the samples), the mean half's sum over ``axis=1``; in the duals ``α_mean · (ε − KL)`` →
    ``α_mean / (ε − KL)``, the α_std dual subtracted instead of added, ``α_std · (ε − KL)`` → ``α_std / (ε − KL)``
    and ``ε_std − KL`` → ``ε_std + KL``."""
    c = _mstep_case()
    w, x = c["weights"][..., None], c["actions"]
    nll_mean = -np.mean(np.sum(w * _np_log_normal(x, c["online_mean"][None], c["target_std"][None]), axis=0).sum(-1))
    nll_std = -np.mean(np.sum(w * _np_log_normal(x, c["target_mean"][None], c["online_std"][None]), axis=0).sum(-1))
    out = _call(c)
    np.testing.assert_allclose(float(out.policy_loss), nll_mean + nll_std, rtol=1e-5)
    expected = nll_mean + nll_std + np.sum(ALPHA_MEAN * EPS_MEAN) + np.sum(ALPHA_STD * EPS_STD)
    np.testing.assert_allclose(float(out.loss), expected, rtol=1e-5)


def test_the_std_gradient_descends_the_kl_constrained_weighted_nll():
    """d loss / d σ (online std, per state and dimension) = (1/B) Σ_n w_n (1/σ − (a_n − μ_t)² / σ³)  (the weighted
    NLL of the std half) + (α_std / B) (1/σ − σ_t² / σ³)  (the KL penalty): descending it moves σ towards the
    weighted actions' spread about the target mean, held back by α_std. With the spread narrower than σ on
    dimension 0 the step shrinks σ; with α_std → 0 it is the NLL alone. Mutations killed: the std half's sign
    flipped (``−`` → ``+``: the std would move away from the weighted actions), ``w · logp_std`` → ``w / logp_std``
    and its sum over the states (``axis=1``, a gradient scaled by B / N)."""
    c = _mstep_case()
    b = c["weights"].shape[1]
    s, st, w = c["online_std"], c["target_std"], c["weights"][..., None]
    sq = (c["actions"] - c["target_mean"][None]) ** 2
    nll_grad = np.sum(w * (1 / s[None] - sq / s[None] ** 3), axis=0) / b
    spread = np.sum(w * sq, axis=0)  # (B, A) weighted second moment about the target mean
    assert np.all(spread[:, 0] < s[:, 0] ** 2) and np.all(spread[:, 1] > s[:, 1] ** 2)  # narrower, wider
    for alpha_std in (np.zeros(2), ALPHA_STD):
        expected = nll_grad + alpha_std * (1 / s - st**2 / s**3) / b

        def loss(std, alpha_std=alpha_std):
            return _call(c, alpha_std=alpha_std, online_std=std).loss

        grad = np.asarray(jax.grad(loss)(jnp.asarray(s, jnp.float32)))
        np.testing.assert_allclose(grad, expected, rtol=1e-4, atol=1e-6)
        if not alpha_std.any():  # the NLL alone: a descent step moves σ towards the weighted spread
            np.testing.assert_array_equal(np.sign(grad), np.sign(s**2 - spread))


def test_each_dual_grows_its_multiplier_while_its_kl_exceeds_the_bound_and_shrinks_it_otherwise():
    """d loss / d α = ε − KL for each dimension's multiplier (the KL itself without gradient): negative, so gradient
    descent grows α, exactly where the realised KL is above its bound, and positive where it is below. Dimension 0
    of the case is above both bounds, dimension 1 below. Mutations killed: ``α_mean · (ε − KL)`` →
    ``α_mean / (ε − KL)`` (d/dα = 1 / (ε − KL)), the α_std dual subtracted (the sign flipped: α would shrink while
    the constraint is violated), ``α_std / (ε − KL)`` and ``ε_std + KL`` (α_std would always shrink)."""
    c = _mstep_case()
    kl_mean = _np_kl(c["target_mean"], c["target_std"], c["online_mean"], c["target_std"]).mean(0)
    kl_std = _np_kl(c["target_mean"], c["target_std"], c["target_mean"], c["online_std"]).mean(0)
    assert kl_mean[0] > EPS_MEAN > kl_mean[1] and kl_std[0] > EPS_STD > kl_std[1]  # the case is what it claims

    g_mean, g_std = jax.grad(lambda am, as_: _call(c, alpha_mean=am, alpha_std=as_).loss, argnums=(0, 1))(
        jnp.asarray(ALPHA_MEAN, jnp.float32), jnp.asarray(ALPHA_STD, jnp.float32))
    g_mean, g_std = np.asarray(g_mean), np.asarray(g_std)
    np.testing.assert_array_equal(np.sign(g_mean), [-1.0, 1.0])
    np.testing.assert_array_equal(np.sign(g_std), [-1.0, 1.0])
    np.testing.assert_allclose(g_mean, EPS_MEAN - kl_mean, rtol=1e-4)
    np.testing.assert_allclose(g_std, EPS_STD - kl_std, rtol=1e-4)
