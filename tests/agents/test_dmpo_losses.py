"""DMPO's pure loss functions against hand computations and closed forms."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest

from wildwalk.agents.dmpo import losses as L

SUPPORT = jnp.array([0.0, 1.0, 2.0, 3.0, 4.0])


# --- categorical projection --------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "atoms, probs, expected",
    [
        ([1.5], [1.0], [0, 0.5, 0.5, 0, 0]),  # halfway between two support points
        ([2.25], [1.0], [0, 0, 0.75, 0.25, 0]),  # closer to 2 than to 3
        ([3.0], [1.0], [0, 0, 0, 1, 0]),  # exactly on a support point
        ([-3.0], [1.0], [1, 0, 0, 0, 0]),  # below the support: all mass on its lower end
        ([10.0], [1.0], [0, 0, 0, 0, 1]),  # above: upper end
        ([0.5, 3.0], [0.4, 0.6], [0.2, 0.2, 0, 0.6, 0]),  # two atoms, masses add
        ([1.2, 1.6], [0.5, 0.5], [0, 0.6, 0.4, 0, 0]),  # two atoms sharing the same neighbours
    ],
)
def test_categorical_projection_hand_computed(atoms, probs, expected):
    out = L.categorical_projection(jnp.array([atoms]), jnp.array([probs]), SUPPORT)
    np.testing.assert_allclose(out[0], expected, atol=1e-6)


def test_categorical_projection_conserves_mass_and_mean_inside_support():
    rng = np.random.default_rng(0)
    support = jnp.linspace(-10.0, 10.0, 51)
    atoms = jnp.asarray(rng.uniform(-9.9, 9.9, (8, 51)), jnp.float32)
    probs = jax.nn.softmax(jnp.asarray(rng.standard_normal((8, 51)), jnp.float32))
    out = L.categorical_projection(atoms, probs, support)
    np.testing.assert_allclose(out.sum(-1), 1.0, atol=1e-5)
    # The linear split preserves the mean for atoms inside the support.
    np.testing.assert_allclose((out * support).sum(-1), (probs * atoms).sum(-1), atol=1e-4)


def test_critic_loss_target_is_reward_plus_discounted_support():
    # Next-state distribution: all mass on value 2. Target atom = 1 + 0.5 * 2 = 2 -> one-hot on support point 2.
    next_probs = jnp.array([[0.0, 0.0, 1.0, 0.0, 0.0]])
    logits = jnp.log(jnp.array([[0.1, 0.1, 0.6, 0.1, 0.1]]))
    loss, target = L.categorical_critic_loss(logits, jnp.array([1.0]), jnp.array([0.5]), next_probs, SUPPORT)
    np.testing.assert_allclose(target[0], [0, 0, 1, 0, 0], atol=1e-6)
    np.testing.assert_allclose(loss, -math.log(0.6), rtol=1e-5)
    # Discount 0 (a fall): the target is the reward alone, whatever the next state's distribution.
    _, target = L.categorical_critic_loss(logits, jnp.array([3.5]), jnp.array([0.0]), next_probs, SUPPORT)
    np.testing.assert_allclose(target[0], [0, 0, 0, 0.5, 0.5], atol=1e-6)


# --- E-step: temperature dual ---------------------------------------------------------------------------------


def two_action_weights(c: float, eta: float) -> tuple[float, float]:
    """Closed form for N = 2 actions with Q = (0, c): w = (1 - σ(c/η), σ(c/η)), KL to uniform."""
    w1 = 1.0 / (1.0 + math.exp(-c / eta))
    w = (1.0 - w1, w1)
    return w1, sum(x * math.log(2 * x) for x in w)


def test_temperature_dual_value_weights_and_gradient_match_closed_form():
    c, eta, eps = 3.0, 1.5, 0.1
    q = jnp.array([[0.0], [c]])  # (N=2, B=1)
    weights, loss = L.temperature_dual_loss(q, eps, jnp.asarray(eta))
    w1, kl = two_action_weights(c, eta)
    np.testing.assert_allclose(weights[:, 0], [1 - w1, w1], rtol=1e-6)
    np.testing.assert_allclose(loss, eta * eps + eta * math.log((1 + math.exp(c / eta)) / 2), rtol=1e-6)
    # dg/dη = ε − KL(q || uniform): the dual pushes η until the weights are exactly ε from uniform.
    grad = jax.grad(lambda t: L.temperature_dual_loss(q, eps, t)[1])(jnp.asarray(eta))
    np.testing.assert_allclose(grad, eps - kl, rtol=1e-5)
    np.testing.assert_allclose(L.nonparametric_kl(weights), kl, rtol=1e-4)


def test_temperature_dual_minimum_is_the_closed_form_temperature():
    c, eps = 3.0, 0.1
    # Closed form: KL(w1) = ε  ->  solve for w1 in (1/2, 1) by bisection, then η* = c / logit(w1).
    lo, hi = 0.5, 1.0 - 1e-12
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        kl = mid * math.log(2 * mid) + (1 - mid) * math.log(2 * (1 - mid))
        lo, hi = (mid, hi) if kl < eps else (lo, mid)
    eta_star = c / math.log(lo / (1 - lo))

    q = jnp.array([[0.0], [c]])
    raw = jnp.asarray(L.inverse_softplus(10.0))
    opt = optax.adam(0.05)
    state = opt.init(raw)

    @jax.jit
    def step(raw, state):
        g = jax.grad(lambda r: L.temperature_dual_loss(q, eps, L.softplus_dual(r))[1])(raw)
        updates, state = opt.update(g, state)
        return optax.apply_updates(raw, updates), state

    for _ in range(3000):
        raw, state = step(raw, state)
    np.testing.assert_allclose(L.softplus_dual(raw), eta_star, rtol=1e-2)
    weights, _ = L.temperature_dual_loss(q, eps, L.softplus_dual(raw))
    np.testing.assert_allclose(L.nonparametric_kl(weights), eps, rtol=2e-2)


def test_softplus_dual_is_positive_and_inverts():
    np.testing.assert_allclose(L.softplus_dual(jnp.asarray(L.inverse_softplus(10.0))), 10.0, rtol=1e-6)
    np.testing.assert_allclose(L.softplus_dual(jnp.asarray(L.inverse_softplus(1000.0))), 1000.0, rtol=1e-6)
    assert float(L.softplus_dual(jnp.asarray(-18.0))) > 0.0


def test_action_penalty_cost_is_minus_distance_outside_box():
    a = jnp.array([[0.5, -0.2], [1.5, 0.0], [-3.0, 2.0]])
    np.testing.assert_allclose(L.action_penalty_cost(a), [0.0, -0.5, -math.sqrt(4 + 1)], rtol=1e-6)


# --- M-step: per-dimension KL terms ---------------------------------------------------------------------------


def gaussian_kl(m1, s1, m2, s2):
    """KL(N(m1, s1²) || N(m2, s2²)), the textbook formula, per dimension."""
    return np.log(s2 / s1) + (s1**2 + (m1 - m2) ** 2) / (2 * s2**2) - 0.5


def test_per_dimension_kl_terms_match_direct_computation():
    rng = np.random.default_rng(1)
    tm, om = rng.standard_normal((4, 3)), rng.standard_normal((4, 3))
    ts, os_ = rng.uniform(0.2, 2.0, (4, 3)), rng.uniform(0.2, 2.0, (4, 3))
    np.testing.assert_allclose(L.kl_mean_per_dim(tm, ts, om), gaussian_kl(tm, ts, om, ts), rtol=1e-5)
    np.testing.assert_allclose(L.kl_std_per_dim(ts, os_), gaussian_kl(tm, ts, tm, os_), rtol=1e-5)
    # Monte-Carlo check of one entry, independent of any formula: E_{x~p}[log p(x) - log q(x)].
    x = rng.normal(tm[0, 0], ts[0, 0], 400_000)
    logp = -0.5 * ((x - tm[0, 0]) / ts[0, 0]) ** 2 - np.log(ts[0, 0])
    logq = -0.5 * ((x - om[0, 0]) / ts[0, 0]) ** 2 - np.log(ts[0, 0])
    np.testing.assert_allclose(np.mean(logp - logq), L.kl_mean_per_dim(tm, ts, om)[0, 0], rtol=2e-2, atol=2e-3)

    # decoupled_mstep_loss reports them per dimension, averaged over states.
    actions = jnp.zeros((2, 4, 3))
    weights = jnp.full((2, 4), 0.5)
    out = L.decoupled_mstep_loss(om, os_, tm, ts, actions, weights, jnp.ones(3), jnp.ones(3), 0.1, 0.1)
    np.testing.assert_allclose(out.kl_mean, gaussian_kl(tm, ts, om, ts).mean(0), rtol=1e-5)
    np.testing.assert_allclose(out.kl_std, gaussian_kl(tm, ts, tm, os_).mean(0), rtol=1e-5)


def test_gaussian_log_prob_matches_formula():
    x, m, s = np.array([[0.3, -1.0]]), np.array([[0.0, 0.5]]), np.array([[1.0, 2.0]])
    expected = np.sum(-0.5 * ((x - m) / s) ** 2 - np.log(s) - 0.5 * np.log(2 * np.pi), -1)
    np.testing.assert_allclose(L.gaussian_log_prob(x, m, s), expected, rtol=1e-6)


# --- M-step: moves towards the weighted actions, inside its bounds ----------------------------------------------


def run_mstep(eps_mean: float, eps_std: float, steps: int = 3000):
    """Fit a state-independent 2-D Gaussian by the M-step. Target policy N(0, 1). The E-step weights favour
    positive values of dimension 0 and ignore dimension 1. Returns (mean, std, kl_mean, kl_std, alphas)."""
    rng = np.random.default_rng(2)
    n, b = 256, 8
    t_mean, t_std = jnp.zeros((b, 2)), jnp.ones((b, 2))
    actions = jnp.asarray(rng.standard_normal((n, b, 2)), jnp.float32)
    weights, _ = L.temperature_dual_loss(actions[..., 0], 0.1, jnp.asarray(1.0))  # Q(a) = a_0
    params = {"mean": jnp.zeros(2), "log_std": jnp.zeros(2),  # multipliers start at the DMPOConfig defaults
              "alpha_mean": jnp.full(2, L.inverse_softplus(10.0)), "alpha_std": jnp.full(2, L.inverse_softplus(1000.0))}
    opt = optax.multi_transform({"policy": optax.adam(1e-2), "dual": optax.adam(1e-2)},
                                {"mean": "policy", "log_std": "policy", "alpha_mean": "dual", "alpha_std": "dual"})
    state = opt.init(params)

    def loss(p):
        mean = jnp.broadcast_to(p["mean"], (b, 2))
        std = jnp.broadcast_to(jnp.exp(p["log_std"]), (b, 2))
        out = L.decoupled_mstep_loss(mean, std, t_mean, t_std, actions, weights, L.softplus_dual(p["alpha_mean"]),
                                     L.softplus_dual(p["alpha_std"]), eps_mean, eps_std)
        return out.loss, out

    @jax.jit
    def step(p, s):
        g, out = jax.grad(loss, has_aux=True)(p)
        u, s = opt.update(g, s)
        p = optax.apply_updates(p, u)
        p = {**p, "alpha_mean": jnp.maximum(p["alpha_mean"], -18.0), "alpha_std": jnp.maximum(p["alpha_std"], -18.0)}
        return p, s, out

    for _ in range(steps):
        params, state, out = step(params, state)
    weighted_mean = np.asarray(jnp.sum(weights[..., None] * actions, axis=0).mean(0))
    return params, out, weighted_mean


def test_mstep_moves_mean_towards_higher_weighted_actions_within_kl_bound():
    eps_mean = 0.005
    params, out, weighted_mean = run_mstep(eps_mean=eps_mean, eps_std=1e-4)
    mean = np.asarray(params["mean"])
    assert weighted_mean[0] > 0.5  # the weighted actions sit well to the positive side ...
    assert mean[0] > 0.5 * math.sqrt(2 * eps_mean)  # ... and the policy moved that way,
    # ... but only as far as its bound allows: KL = mean² / 2 per dimension must be ≈ ≤ ε_mean.
    assert float(out.kl_mean[0]) <= 1.3 * eps_mean
    assert mean[0] < 1.3 * math.sqrt(2 * eps_mean) < weighted_mean[0]
    assert abs(mean[1]) < 0.5 * math.sqrt(2 * eps_mean)  # dimension 1 had nothing to gain
    assert np.all(np.asarray(out.kl_std) <= 1.3 * 1e-4)


def test_mstep_without_binding_constraint_reaches_the_weighted_mean():
    params, out, weighted_mean = run_mstep(eps_mean=10.0, eps_std=10.0, steps=3000)
    np.testing.assert_allclose(np.asarray(params["mean"]), weighted_mean, atol=0.05)
