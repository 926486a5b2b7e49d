"""The M-step's std half and its α_std dual, run: weighted actions whose spread differs from the target policy's
(narrower on one dimension, wider on the other), with ε_std loose enough for the std to move and tight enough that
the weighted actions' own spread is out of reach, so α_std must grow until the constraint holds. Expectations come
from the Gaussian KL and the constrained problem's optimality conditions, not from the module. About ten seconds.

Each test names the mutations of ``wildwalk/agents/dmpo/losses.py`` it fails on (``make mutation``); the cheaper
tests of ``test_dmpo_losses_edges.py`` fail on them too, this one shows what they would do to a learner.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import optax

from wildwalk.agents.dmpo import losses as L

EPS_STD = 0.02
ALPHA_STD_START = 1.0


def _kl_std(sigma: float) -> float:
    """KL(N(0, 1) || N(0, σ²)), the textbook formula: target std 1."""
    return math.log(sigma) + 0.5 / sigma**2 - 0.5


def _bound_std(lo: float, hi: float) -> float:
    """The σ in [lo, hi] where the KL reaches ε_std (bisection; the KL is monotone on either side of 1)."""
    f = lambda s: _kl_std(s) - EPS_STD  # noqa: E731
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if (f(mid) > 0) == (f(lo) > 0) else (lo, mid)
    return 0.5 * (lo + hi)


def test_the_std_moves_towards_the_weighted_spread_until_its_kl_bound_binds_and_alpha_std_grows_to_hold_it():
    """Target N(0, 1) on both dimensions; E-step weights from Q(a) = −a₀² + a₁²/4 at η = 1, so the weighted
    actions' spread is ≈ 0.58 on dimension 0 and ≈ 1.4 on dimension 1, both beyond ε_std = 0.02 (σ ≈ 0.87 and
    ≈ 1.16). Descending the M-step loss (std and α_std together, from α_std = 1) must move each std towards its
    weighted spread, stop it where KL = ε_std, and leave α_std at the multiplier the optimality condition asks
    for: d/dσ [weighted NLL + α · KL] = 0. Mutations killed: the std half's sign flipped (``−`` → ``+``: each std
    moves away from its weighted spread), its sum over the states (``axis=1``: a std gradient B / N as large, so a
    multiplier B / N as large), ``w · logp_std`` → ``w / logp_std``, the α_std dual subtracted or ``ε_std − KL`` →
    ``ε_std + KL`` (α_std only shrinks and the std runs past its bound), ``α_std · (ε − KL)`` → ``α_std / (ε − KL)``
    (each checked by applying it by hand)."""
    rng = np.random.default_rng(3)
    n, b = 128, 4
    t_mean, t_std = jnp.zeros((b, 2)), jnp.ones((b, 2))
    actions = jnp.asarray(rng.standard_normal((n, b, 2)), jnp.float32)
    weights, _ = L.temperature_dual_loss(-actions[..., 0] ** 2 + 0.25 * actions[..., 1] ** 2, 0.1, jnp.asarray(1.0))
    second = np.sum(np.asarray(weights)[..., None] * np.asarray(actions) ** 2, axis=0)  # (B, A) about the mean 0
    spread = np.sqrt(second.mean(0))
    assert spread[0] < 0.7 and spread[1] > 1.3  # narrower and wider than the target's 1 ...
    bound = np.array([_bound_std(spread[0], 1.0), _bound_std(1.0, spread[1])])
    assert _kl_std(spread[0]) > 5 * EPS_STD and _kl_std(spread[1]) > 2 * EPS_STD  # ... and out of ε_std's reach

    params = {"mean": jnp.zeros(2), "log_std": jnp.zeros(2), "alpha_mean": jnp.full(2, L.inverse_softplus(10.0)),
              "alpha_std": jnp.full(2, L.inverse_softplus(ALPHA_STD_START))}
    opt = optax.adam(1e-2)

    def loss(p):
        mean = jnp.broadcast_to(p["mean"], (b, 2))
        std = jnp.broadcast_to(jnp.exp(p["log_std"]), (b, 2))
        out = L.decoupled_mstep_loss(mean, std, t_mean, t_std, actions, weights, L.softplus_dual(p["alpha_mean"]),
                                     L.softplus_dual(p["alpha_std"]), 0.01, EPS_STD)
        return out.loss, out

    def step(carry, _):
        p, s = carry
        g, out = jax.grad(loss, has_aux=True)(p)
        u, s = opt.update(g, s)
        return (optax.apply_updates(p, u), s), out.kl_std

    (params, _), kl_std = jax.jit(lambda p, s: jax.lax.scan(step, (p, s), None, length=1000))(params, opt.init(params))
    std = np.exp(np.asarray(params["log_std"]))
    alpha_std = np.asarray(L.softplus_dual(params["alpha_std"]))

    assert std[0] < 1.0 < std[1]  # towards the weighted spread on both dimensions ...
    np.testing.assert_allclose(std, bound, atol=0.01)  # ... as far as the bound, not to the spread itself
    assert np.all(np.asarray(kl_std[-200:]) <= 1.05 * EPS_STD)  # the constraint holds once it has settled
    # KKT: (1/B) Σ_b (1/σ − s_b² / σ³) + α (1/σ − 1/σ³) = 0 (the KL's σ-derivative, target std 1)
    kkt = -np.mean(1 / std - second / std**3, axis=0) / (1 / std - 1 / std**3)
    assert np.all(alpha_std > 1.3 * ALPHA_STD_START)  # the multiplier had to grow to hold the bound
    np.testing.assert_allclose(alpha_std, kkt, rtol=0.05)
