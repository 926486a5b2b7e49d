"""DMPO's losses as pure functions of arrays (no networks, no state), so each can be tested on its own.

Shapes: B batch, N sampled actions per state, A action dimensions, K critic atoms. Sampled quantities are laid out
(N, B, ...) so that the E-step normalises over axis 0.

References (facts, not code): Abdolmaleki et al. 2018 "Maximum a Posteriori Policy Optimisation" (MPO, decoupled
KL constraints), Abdolmaleki et al. 2020 "A distributional view on multi-objective policy optimization" (MO-MPO;
action penalisation as a second objective), Bellemare et al. 2017 (categorical critic, projection), Acme's MPO.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

MPO_FLOAT_EPSILON = 1e-8  # added to every softplus-parameterised dual so it stays strictly positive


def softplus_dual(raw: jax.Array) -> jax.Array:
    """Dual variables live in R as ``raw``; the multiplier itself is softplus(raw) + 1e-8 > 0."""
    return jax.nn.softplus(raw) + MPO_FLOAT_EPSILON


def inverse_softplus(x: float) -> float:
    """``raw`` such that softplus(raw) == x, to initialise duals at a chosen value."""
    import math

    return float(x + math.log(-math.expm1(-x)))


# --- policy evaluation: categorical critic --------------------------------------------------------------------


def categorical_projection(atoms: jax.Array, probs: jax.Array, support: jax.Array) -> jax.Array:
    """Project a distribution with mass ``probs`` on (arbitrary) ``atoms`` onto the fixed, evenly spaced
    ``support`` (C51's L2 projection): each atom's mass is split between the two neighbouring support points in
    proportion to closeness; atoms outside the support go to its ends.

    atoms, probs: (B, K'); support: (K,) -> (B, K), rows sum to the rows of ``probs``.
    """
    v_min, v_max = support[0], support[-1]
    delta = (v_max - v_min) / (support.shape[0] - 1)
    clipped = jnp.clip(atoms, v_min, v_max)  # (B, K')
    # Hat function: weight of atom i on support point j is max(0, 1 - |z_i - s_j| / delta).
    w = jnp.clip(1.0 - jnp.abs(clipped[:, None, :] - support[None, :, None]) / delta, 0.0, 1.0)  # (B, K, K')
    return jnp.einsum("bjk,bk->bj", w, probs)


def categorical_critic_loss(
    logits: jax.Array, reward: jax.Array, discount: jax.Array, target_probs: jax.Array, support: jax.Array
) -> tuple[jax.Array, jax.Array]:
    """Cross-entropy between the online critic's distribution and the projected n-step target.

    logits: (B, K) online critic at (o_t, a_t); reward, discount: (B,) n-step sum and bootstrap factor
    (γ^k · Π d); target_probs: (B, K) target critic's distribution at o_{t+k}, already mixed over actions sampled
    from the target policy. Returns (mean loss, projected target (B, K)).
    """
    target_atoms = reward[:, None] + discount[:, None] * support[None, :]
    target = jax.lax.stop_gradient(categorical_projection(target_atoms, target_probs, support))
    loss = -jnp.sum(target * jax.nn.log_softmax(logits, axis=-1), axis=-1)
    return jnp.mean(loss), target


# --- policy improvement: MPO E-step --------------------------------------------------------------------------


def state_mean(x: jax.Array, state_mask: jax.Array | None = None, axis: int = -1) -> jax.Array:
    """Mean over the batch's states (``axis`` of x), over only those with mask 1 when a (B,) mask is given. A
    batch with no state left gives 0, not NaN: nothing to improve there, so no update either."""
    if state_mask is None:
        return jnp.mean(x, axis=axis)
    states_first = jnp.moveaxis(x, axis, 0)
    mask = state_mask.reshape((-1,) + (1,) * (states_first.ndim - 1))
    return jnp.sum(states_first * mask, axis=0) / jnp.maximum(jnp.sum(state_mask), 1.0)


def temperature_dual_loss(q: jax.Array, epsilon: float, temperature: jax.Array,
                          state_mask: jax.Array | None = None) -> tuple[jax.Array, jax.Array]:
    """E-step: non-parametric weights q(a|s) ∝ π_target(a|s) exp(Q(s,a)/η) and the dual of η.

    With actions sampled from π_target, the weights are a softmax of Q/η over the N samples. η minimises
        g(η) = η ε + η · mean_s log( (1/N) Σ_i exp(Q(s, a_i) / η) ),
    whose derivative is ε − mean_s KL(q(·|s) || uniform): at the optimum the weights are exactly ε away (in KL)
    from the target policy's samples.

    q: (N, B); state_mask: (B,) 1 for the states whose policy is improved (None: all). Returns (weights (N, B)
    without gradient, dual loss g(η)).
    """
    tempered = q / temperature
    weights = jax.lax.stop_gradient(jax.nn.softmax(tempered, axis=0))
    log_mean_exp = jax.nn.logsumexp(tempered, axis=0) - jnp.log(q.shape[0])
    loss = temperature * (epsilon + state_mean(log_mean_exp, state_mask))
    return weights, loss


def nonparametric_kl(weights: jax.Array, state_mask: jax.Array | None = None) -> jax.Array:
    """Realised KL(q(·|s) || uniform over the N samples), mean over the (masked) states; compare with ε."""
    n = weights.shape[0]
    return state_mean(jnp.sum(weights * jnp.log(n * weights + MPO_FLOAT_EPSILON), axis=0), state_mask)


def action_penalty_cost(actions: jax.Array, reach: jax.Array | float = 1.0) -> jax.Array:
    """MO-MPO's action-penalty objective: minus the distance of each sampled action from the box [-reach, reach]
    (the actions the actors can send: [-1, 1], or less while a run's action reach is narrowed)."""
    return -jnp.linalg.norm(actions - jnp.clip(actions, -reach, reach), axis=-1)


# --- policy improvement: M-step with decoupled, per-dimension KL constraints ---------------------------------------


def gaussian_log_prob(x: jax.Array, mean: jax.Array, std: jax.Array) -> jax.Array:
    """Diagonal Gaussian log-density, summed over the last axis."""
    z = (x - mean) / std
    return jnp.sum(-0.5 * z**2 - jnp.log(std) - 0.5 * jnp.log(2.0 * jnp.pi), axis=-1)


def kl_mean_per_dim(target_mean, target_std, online_mean) -> jax.Array:
    """KL( N(μ_t, σ_t) || N(μ, σ_t) ) per dimension: only the mean differs."""
    return 0.5 * jnp.square((online_mean - target_mean) / target_std)


def kl_std_per_dim(target_std, online_std) -> jax.Array:
    """KL( N(μ_t, σ_t) || N(μ_t, σ) ) per dimension: only the standard deviation differs."""
    return jnp.log(online_std / target_std) + 0.5 * jnp.square(target_std / online_std) - 0.5


class MStepOutputs(NamedTuple):
    loss: jax.Array  # what the policy and the two multipliers descend (weighted ML + KL penalties + duals)
    policy_loss: jax.Array  # weighted negative log-likelihood (mean part + std part)
    kl_mean: jax.Array  # (A,) realised per-dimension KLs, mean over states
    kl_std: jax.Array  # (A,)


def decoupled_mstep_loss(
    online_mean: jax.Array,  # (B, A)
    online_std: jax.Array,  # (B, A)
    target_mean: jax.Array,  # (B, A)
    target_std: jax.Array,  # (B, A)
    actions: jax.Array,  # (N, B, A) sampled from the target policy
    weights: jax.Array,  # (N, B) from the E-step (summed over objectives), no gradient
    alpha_mean: jax.Array,  # (A,)
    alpha_std: jax.Array,  # (A,)
    epsilon_mean: float,
    epsilon_std: float,
    state_mask: jax.Array | None = None,  # (B,): 1 for the states whose policy is improved (None: all)
) -> MStepOutputs:
    """Weighted maximum likelihood, fitting the mean and the std separately (MPO's decoupled update).

    The mean is fitted with the std held at the target's, the std with the mean held at the target's, so the two
    KL constraints act on the two parts independently: a tight ε on the std stops premature collapse of exploration
    while the mean moves freely within ε_mean. Each constraint is per action dimension with its own multiplier α,
    trained by its dual  α (ε − KL)  (α grows while the KL exceeds its bound and shrinks otherwise).
    """
    logp_mean = gaussian_log_prob(actions, online_mean[None], target_std[None])  # (N, B)
    logp_std = gaussian_log_prob(actions, target_mean[None], online_std[None])
    policy_loss = (-state_mean(jnp.sum(weights * logp_mean, axis=0), state_mask)
                   - state_mean(jnp.sum(weights * logp_std, axis=0), state_mask))

    kl_mean = state_mean(kl_mean_per_dim(target_mean, target_std, online_mean), state_mask, axis=0)  # (A,)
    kl_std = state_mean(kl_std_per_dim(target_std, online_std), state_mask, axis=0)  # (A,)
    sg = jax.lax.stop_gradient
    penalty = jnp.sum(sg(alpha_mean) * kl_mean) + jnp.sum(sg(alpha_std) * kl_std)
    dual = jnp.sum(alpha_mean * (epsilon_mean - sg(kl_mean))) + jnp.sum(alpha_std * (epsilon_std - sg(kl_std)))
    return MStepOutputs(policy_loss + penalty + dual, policy_loss, kl_mean, kl_std)
