"""The DMPO learner: one jit-compiled pure function ``sgd_step(state, batch) -> (state, metrics)`` and a thin
stateful wrapper (``DMPOLearner``) that owns the current state, its version and checkpoints.

One step, top to bottom (see ``dmpo_losses``):
  0. With ``mirror_probability`` (an env with a left-right mirror): that share of the sampled (o, a, o') reflected
     (augment.py). With ``image_shift`` (vision): every sampled o and o' shifted by a few pixels (DrQ).
  1. At the bootstrap states o' = o_{t+k}: sample N actions from the target policy; score them with the target
     critic (its distribution for the critic target, its mean for the E-step). With ``critic_batch_renorm``
     (CrossQ) there is no target critic: the online critic scores them in one joint training-mode pass with the
     replay's (o, a), its batch statistics pooled over both, its outputs at o' without gradient.
  2. Critic: cross-entropy to the projected n-step target, the bootstrap a mixture over the N sampled actions
     (or, with ``critic_bootstrap="mean"``, the target critic at the target policy's mean action). With
     ``num_critics`` > 1 every member fits that one target, bootstrapped per action from the lower-valued of
     ``critic_min_over`` members drawn at random, and the E-step scores with the members' mean (REDQ).
     Its gradient also trains the image encoder; nothing else does.
  3. Policy (MPO) at o': E-step weights from the temperature dual (plus the action-penalty objective), then the
     decoupled weighted-maximum-likelihood M-step with per-dimension KL constraints. The policy sees the online
     encoder's embedding through stop_gradient — the same embedding the actors compute.
  4. Adam with gradient-norm clipping per optimiser (policy, critic+encoder, duals); duals floored; hard target
     copies every ``target_policy_update_period`` / ``target_critic_update_period`` applied steps. With
     ``policy_update_period`` k > 1 the policy and the duals move only every k-th step (the critic every step).
  5. A non-finite loss or gradient leaves every parameter and optimiser state as it was and counts a skip.
  6. With ``reset_interval``: after every that many applied steps, networks, targets, duals and optimiser moments
     are drawn afresh (``reset_networks``); the counters and the replay stay.

Using o' for the policy step, as Acme's TF DMPO does, lets one set of target-policy samples and one target-critic
evaluation serve both the critic bootstrap and the E-step.
"""

from __future__ import annotations

import functools
from typing import Any, NamedTuple

import flax.serialization
import jax
import jax.numpy as jnp
import numpy as np
import optax

from wildwalk.agents.dmpo import losses as L
from wildwalk.agents.dmpo.augment import mirror_transitions, shift_observation
from wildwalk.agents.dmpo.config import DMPOConfig
from wildwalk.agents.dmpo.networks import DMPONetworks
from wildwalk.errors import ConfigError
from wildwalk.types import Batch, MirrorSpec


class TrainState(NamedTuple):
    params: dict  # {"encoder", "policy", "critic"}
    target_params: dict  # same structure; the target critic includes the target encoder
    duals: dict  # raw (pre-softplus) dual variables
    opt_state: dict  # {"policy", "critic", "dual"}
    steps: jax.Array  # applied updates (int32)
    skipped: jax.Array  # updates skipped because of a non-finite loss or gradient (int32)
    key: jax.Array


def make_optimisers(config: DMPOConfig) -> dict[str, optax.GradientTransformation]:
    def adam(lr, b1=0.9):
        return optax.chain(optax.clip_by_global_norm(config.max_grad_norm), optax.adam(lr, b1=b1))

    return {
        "policy": adam(config.policy_learning_rate, config.adam_beta1),
        "critic": adam(config.critic_learning_rate, config.adam_beta1),  # over {"encoder", trainable(critic)}
        "dual": adam(config.dual_learning_rate),
    }


def trainable(variables: dict) -> dict:
    """A module's variables less its ``batch_stats`` (running averages, set by the forward pass, not by Adam)."""
    return {k: v for k, v in variables.items() if k != "batch_stats"}


def init_duals(config: DMPOConfig, action_dim: int) -> dict:
    full = lambda value: jnp.full((action_dim,), L.inverse_softplus(value), jnp.float32)  # noqa: E731
    return {
        "temperature": jnp.asarray(L.inverse_softplus(config.init_temperature), jnp.float32),
        "penalty_temperature": jnp.asarray(L.inverse_softplus(config.init_temperature), jnp.float32),
        "alpha_mean": full(config.init_alpha_mean),  # per action dimension
        "alpha_std": full(config.init_alpha_stddev),
    }


def init_state(networks: DMPONetworks, config: DMPOConfig, key: jax.Array) -> TrainState:
    key, k_init = jax.random.split(key)
    params = networks.init(k_init)
    duals = init_duals(config, networks.action_dim)
    opt = make_optimisers(config)
    opt_state = {
        "policy": opt["policy"].init(params["policy"]),
        "critic": opt["critic"].init({"encoder": params["encoder"], "critic": trainable(params["critic"])}),
        "dual": opt["dual"].init(duals),
    }
    copy = jax.tree.map(jnp.array, params)
    zero = jnp.zeros((), jnp.int32)
    state = TrainState(params, copy, duals, opt_state, zero, zero, key)
    # Every leaf its own buffer: the jitted step donates the state, and a buffer may be donated only once.
    return jax.tree.map(lambda x: jnp.array(x, copy=True), state)


def reset_networks(networks: DMPONetworks, config: DMPOConfig, state: TrainState, key: jax.Array) -> TrainState:
    """``state`` with everything learned drawn afresh — parameters, targets (= the new parameters), duals and
    optimiser moments, as ``init_state`` draws them from ``key`` — and its counters and random key kept, so the
    update count, the skip count and the sampling stream go on as if nothing had happened. Pure."""
    fresh = init_state(networks, config, key)
    return fresh._replace(steps=state.steps, skipped=state.skipped, key=state.key)


def reset_key(key: jax.Array, steps: jax.Array) -> jax.Array:
    """The key a reset after ``steps`` applied updates draws its networks from: folded out of the step's key, so
    turning resets on does not change the random stream of the updates between them."""
    return jax.random.fold_in(key, steps)


def dmpo_losses(
    networks: DMPONetworks,
    config: DMPOConfig,
    params: dict,
    duals: dict,
    target_params: dict,
    batch: Batch,
    key: jax.Array,
    mirror: MirrorSpec | None = None,
    reach: jax.Array | float = 1.0,
    learner_steps: jax.Array | int = 0,
) -> tuple[dict[str, jax.Array], dict[str, jax.Array], dict | None]:
    """All DMPO losses for one batch, as a pure function of (params, duals); differentiate their sum.

    ``reach``: the box [-reach, reach] the actors' actions are clipped to now (``train.action_reach_ramp``; 1 =
    the whole action space). The target critic scores each sampled action as clipped into that box (what an actor
    would execute) and the action penalty holds the samples to it, so the policy is not improved toward actions
    the critic has never seen executed.

    ``learner_steps``: applied updates so far (a batch-renormalised critic's warm-up counts them).

    Returns ({"critic", "policy", "dual"} losses, metrics, the critic's new ``batch_stats`` or None). The "policy"
    loss reaches only the policy's parameters, "critic" only the encoder's and the critic's, "dual" only the duals.
    """
    enc, pol, cri = networks.encoder, networks.policy, networks.critic
    support = jnp.asarray(networks.support)
    sg = jax.lax.stop_gradient
    n = config.num_samples

    observation, action, next_observation = batch.observation, batch.action, batch.next_observation
    if mirror is not None and config.mirror_probability > 0:  # reflected transitions: the same reward
        key, k_mirror = jax.random.split(key)
        observation, action, next_observation = mirror_transitions(observation, action, next_observation, mirror,
                                                                   k_mirror, config.mirror_probability)
    if config.image_shift > 0 and networks.spec.image_keys:  # DrQ: the learner sees randomly shifted views
        key, k_obs, k_next = jax.random.split(key, 3)
        observation = shift_observation(observation, networks.spec.image_keys, k_obs, config.image_shift)
        next_observation = shift_observation(next_observation, networks.spec.image_keys, k_next, config.image_shift)

    # 1. Target side at the bootstrap states o'.
    next_features = enc.apply(params["encoder"], next_observation)  # the online encoder at o'
    policy_features = sg(next_features)  # what the actors see, no gradient
    t_mean, t_std = pol.apply(target_params["policy"], policy_features)
    if config.critic_dropout > 0.0:  # DroQ: dropout in the target's and the online critic's forward passes
        key, k_target_drop, k_online_drop = jax.random.split(key, 3)
        target_drop = {"deterministic": False, "rngs": {"dropout": k_target_drop}}
        online_drop = {"deterministic": False, "rngs": {"dropout": k_online_drop}}
    else:  # no extra key split: the updates without dropout stay exactly as they were
        target_drop = online_drop = {}
    ensemble = config.num_critics > 1
    if ensemble:  # which members the bootstrap's minimum is over (a single critic draws nothing: same stream)
        key, k_members = jax.random.split(key)
        members = jax.random.permutation(k_members, config.num_critics)[:config.critic_min_over]
    actions = t_mean + t_std * jax.random.normal(key, (n, *t_mean.shape))  # (N, B, A)
    # Scored as executed: the actors clip to the reach (the critic itself clips to [-1, 1]), so a sample outside
    # it is valued as its clipped version, never by extrapolating past what the replay holds.
    executed = jnp.clip(actions, -reach, reach)
    executed_mean = jnp.clip(t_mean, -reach, reach)
    features = enc.apply(params["encoder"], observation)
    new_batch_stats = None
    if config.critic_batch_renorm:  # CrossQ: one joint pass of the online critic, no target critic
        renorm = (jnp.asarray(learner_steps) >= config.batch_renorm_warmup).astype(jnp.float32)
        # The mean bootstrap's action joins the samples at o' (one more row of that half of the statistics).
        scored = executed if config.critic_bootstrap != "mean" else jnp.concatenate([executed, executed_mean[None]])
        (logits, joint_next), updated = cri.apply(params["critic"], features, action, next_features, scored,
                                                  renorm=renorm, mutable=["batch_stats"])
        new_batch_stats = sg(updated["batch_stats"])
        next_logits = joint_next[:n]  # (N, B, K)
        mean_logits = joint_next[n] if config.critic_bootstrap == "mean" else None  # (B, K)
    else:
        target_features = enc.apply(target_params["encoder"], next_observation)
        next_logits = cri.apply(target_params["critic"], target_features, executed, **target_drop)  # (N, B, K)
        logits = cri.apply(params["critic"], features, action, **online_drop)
        mean_logits = (cri.apply(target_params["critic"], target_features, executed_mean, **target_drop)
                       if config.critic_bootstrap == "mean" else None)  # (B, K)
    # With an ensemble every critic output has a leading members axis: next_logits (C, N, B, K), logits (C, B, K).
    next_probs = sg(jax.nn.softmax(next_logits, axis=-1))  # (N, B, K)
    next_q = jnp.sum(next_probs * support, axis=-1)  # (N, B): the bootstrap critic's means, the E-step's scores
    if ensemble:  # the bootstrap from the lower of the drawn members, per action; the E-step from their mean
        next_probs = lower_valued(next_probs[members], next_q[members])
        next_q = next_q.mean(0)

    # 2. Critic: n-step distributional TD with the bootstrap a mixture over the sampled actions.
    if config.critic_bootstrap == "mean":  # the value of continuing with the target policy's mean action
        bootstrap_probs = sg(jax.nn.softmax(mean_logits, axis=-1))
        if ensemble:
            bootstrap_probs = bootstrap_probs[members]
            bootstrap_probs = lower_valued(bootstrap_probs, jnp.sum(bootstrap_probs * support, axis=-1))
    else:  # the paper's: a mixture over the target policy's samples
        bootstrap_probs = next_probs.mean(0)
    if ensemble:  # every member fitted to the one target; the sum gives each the gradient a lone critic gets
        member_loss = jax.vmap(lambda lg: L.categorical_critic_loss(lg, batch.reward, batch.discount,
                                                                    bootstrap_probs, support)[0])(logits)
        critic_loss, critic_loss_metric = jnp.sum(member_loss), jnp.mean(member_loss)
    else:
        critic_loss, _ = L.categorical_critic_loss(logits, batch.reward, batch.discount, bootstrap_probs, support)
        critic_loss_metric = critic_loss

    # 3. Policy: E-step (temperature duals), M-step (decoupled per-dimension KL), at the states o' chosen by
    #    config.improve_at_terminal (None: every one).
    improved = None if config.improve_at_terminal else (batch.discount > 0).astype(jnp.float32)
    temperature = L.softplus_dual(duals["temperature"])
    weights, temperature_loss = L.temperature_dual_loss(next_q, config.epsilon, temperature, improved)
    kl_nonparametric = L.nonparametric_kl(weights, improved)
    penalty_temperature = L.softplus_dual(duals["penalty_temperature"])
    if config.action_penalization:
        p_weights, p_loss = L.temperature_dual_loss(L.action_penalty_cost(actions, reach), config.epsilon_penalty,
                                                    penalty_temperature, improved)
        weights, temperature_loss = weights + p_weights, temperature_loss + p_loss
    alpha_mean, alpha_std = L.softplus_dual(duals["alpha_mean"]), L.softplus_dual(duals["alpha_std"])
    o_mean, o_std = pol.apply(params["policy"], policy_features)
    m = L.decoupled_mstep_loss(o_mean, o_std, sg(t_mean), sg(t_std), sg(actions), weights, alpha_mean, alpha_std,
                               config.epsilon_mean, config.epsilon_stddev, improved)

    q = jnp.sum(jax.nn.softmax(logits, axis=-1) * support, axis=-1)  # (B,), or (C, B) with an ensemble
    spread = {}
    if ensemble:  # how far the members disagree at the replay's (o, a): what the pessimism acts on
        spread = {"q_member_spread": jnp.mean(jnp.max(q, axis=0) - jnp.min(q, axis=0))}
        q = q.mean(0)
    metrics = {
        **spread,
        "critic_loss": critic_loss_metric,
        "policy_loss": m.policy_loss,
        "temperature": temperature,
        "penalty_temperature": penalty_temperature,
        "alpha_mean": jnp.mean(alpha_mean),
        "alpha_std": jnp.mean(alpha_std),
        "kl_mean": jnp.mean(m.kl_mean),
        "kl_mean_max": jnp.max(m.kl_mean),
        "kl_mean_bound": jnp.asarray(config.epsilon_mean),
        "kl_std": jnp.mean(m.kl_std),
        "kl_std_max": jnp.max(m.kl_std),
        "kl_std_bound": jnp.asarray(config.epsilon_stddev),
        "kl_nonparametric": kl_nonparametric,
        "kl_nonparametric_bound": jnp.asarray(config.epsilon),
        "action_reach": jnp.asarray(reach, jnp.float32),
        "policy_std": jnp.mean(o_std),
        "policy_mean_abs": jnp.mean(jnp.abs(o_mean)),
        "q_mean": jnp.mean(q),
        "q_min": jnp.min(q),
        "q_max": jnp.max(q),
        "terminal_fraction": jnp.mean((batch.discount == 0).astype(jnp.float32)),
    }
    # m.loss holds the weighted ML, the KL penalties (policy gradient only) and the α duals (dual gradient only).
    return {"critic": critic_loss, "policy": m.loss, "dual": temperature_loss}, metrics, new_batch_stats


def lower_valued(probs: jax.Array, values: jax.Array) -> jax.Array:
    """Per entry, the distribution of whichever member values it lowest: probs (M, ..., K) and their means
    values (M, ...) -> (...,  K). REDQ's in-target minimisation for a distributional critic — the minimum is
    taken over the members' expected returns and the chosen member's whole distribution is kept (a pointwise
    minimum of probabilities would not be a distribution)."""
    lowest = jnp.argmin(values, axis=0)  # (...)
    return jnp.take_along_axis(probs, lowest[None, ..., None], axis=0)[0]


def sgd_step(networks: DMPONetworks, config: DMPOConfig, state: TrainState, batch: Batch,
             mirror: MirrorSpec | None = None, reach: jax.Array | float = 1.0):
    """One learner step. Pure: (state, batch, reach) -> (state, metrics). jit it with networks, config and mirror
    bound; ``reach`` (see :func:`dmpo_losses`) is traced, so a schedule of it never recompiles."""
    opt = make_optimisers(config)
    key, k_sample = jax.random.split(state.key)

    def total_loss(params, duals):
        parts, metrics, batch_stats = dmpo_losses(networks, config, params, duals, state.target_params, batch,
                                                  k_sample, mirror, reach, state.steps)
        return parts["critic"] + parts["policy"] + parts["dual"], (parts, metrics, batch_stats)

    (_, (parts, metrics, batch_stats)), (g_params, g_duals) = jax.value_and_grad(
        total_loss, argnums=(0, 1), has_aux=True)(state.params, state.duals)
    g_params = {**g_params, "critic": trainable(g_params["critic"])}  # running averages are not learned
    g_critic = {"encoder": g_params["encoder"], "critic": g_params["critic"]}
    pick = lambda cond, new, old: jax.tree.map(lambda a, b: jnp.where(cond, a, b), new, old)  # noqa: E731

    u_policy, s_policy = opt["policy"].update(g_params["policy"], state.opt_state["policy"])
    u_critic, s_critic = opt["critic"].update(g_critic, state.opt_state["critic"])
    u_dual, s_dual = opt["dual"].update(g_duals, state.opt_state["dual"])
    critic_part = optax.apply_updates({"encoder": state.params["encoder"], "critic": trainable(state.params["critic"])},
                                      u_critic)
    if batch_stats is not None:
        critic_part["critic"] = {**critic_part["critic"], "batch_stats": batch_stats}
    params = {"policy": optax.apply_updates(state.params["policy"], u_policy), **critic_part}
    duals = jax.tree.map(lambda x: jnp.maximum(x, config.min_dual_param), optax.apply_updates(state.duals, u_dual))
    if config.policy_update_period > 1:  # TD3's delay: the policy and its duals move only every that many steps
        move = state.steps % config.policy_update_period == 0
        params["policy"] = pick(move, params["policy"], state.params["policy"])
        s_policy = pick(move, s_policy, state.opt_state["policy"])
        duals = pick(move, duals, state.duals)
        s_dual = pick(move, s_dual, state.opt_state["dual"])

    steps = state.steps + 1
    copy_policy = steps % config.target_policy_update_period == 0
    copy_critic = steps % config.target_critic_update_period == 0
    target_params = {
        "policy": pick(copy_policy, params["policy"], state.target_params["policy"]),
        "encoder": pick(copy_critic, params["encoder"], state.target_params["encoder"]),
        "critic": pick(copy_critic, params["critic"], state.target_params["critic"]),
    }
    opt_state = {"policy": s_policy, "critic": s_critic, "dual": s_dual}

    finite = jnp.all(jnp.stack([jnp.all(jnp.isfinite(x)) for x in jax.tree.leaves((parts, g_params, g_duals))]))
    updated = TrainState(params, target_params, duals, opt_state, steps, state.skipped, key)
    skipped = state._replace(skipped=state.skipped + 1, key=key)
    new_state = pick(finite, updated, skipped)
    if config.reset_interval > 0:  # only an applied update can complete an interval: a skip never resets twice
        due = finite & (new_state.steps % config.reset_interval == 0)
        new_state = jax.lax.cond(due, lambda s: reset_networks(networks, config, s, reset_key(key, s.steps)),
                                 lambda s: s, new_state)
        metrics["network_resets"] = new_state.steps // config.reset_interval

    metrics.update(
        grad_norm_policy=optax.tree.norm(g_params["policy"]),
        grad_norm_critic=optax.tree.norm(g_critic),
        grad_norm_encoder=optax.tree.norm(g_params["encoder"]),
        grad_norm_dual=optax.tree.norm(g_duals),
        skipped_updates=new_state.skipped,
        update_applied=finite.astype(jnp.int32),
    )
    return new_state, metrics


def sgd_steps(networks: DMPONetworks, config: DMPOConfig, state: TrainState, batches: Batch,
              mirror: MirrorSpec | None = None, reach: jax.Array | float = 1.0):
    """``len(batches)`` learner steps in one call: ``sgd_step`` scanned over batches stacked on a leading axis.
    Pure; returns (state, metrics averaged over the steps). The same updates as calling ``sgd_step`` in a loop."""
    step = functools.partial(sgd_step, networks, config, mirror=mirror, reach=reach)
    state, metrics = jax.lax.scan(step, state, batches)
    return state, chunk_metrics(metrics)


def chunk_metrics(metrics: dict) -> dict:
    """Per-step metrics stacked on a leading axis -> one value each: the mean, but the last value of a counter."""
    last = {"skipped_updates", "network_resets"}
    return {k: (v[-1] if k in last else jnp.mean(v.astype(jnp.float32))) for k, v in metrics.items()}


# The per-step metrics of a looped chunk -> chunk_metrics, in one compiled call (retraced per chunk length): done
# eagerly, stacking and averaging each of ~30 metrics costs ~60 op dispatches, ~10 ms a chunk on a 2-core CPU.
_stacked_chunk_metrics = jax.jit(lambda per_step: chunk_metrics(jax.tree.map(lambda *xs: jnp.stack(xs), *per_step)))


def stack_batches(batches: list[Batch]) -> Batch:
    """Batches of the same shapes -> one Batch whose arrays have a leading axis of len(batches)."""
    return jax.tree.map(lambda *xs: np.stack(xs), *batches)


def _as_jax_batch(batch: Batch) -> Batch:
    """Host-side dtype normalisation so the jitted step compiles once: uint8 images stay uint8 (4x less to copy),
    everything else float32."""

    def conv(x):
        x = np.asarray(x)
        return x if x.dtype == np.uint8 else x.astype(np.float32, copy=False)

    return Batch(
        observation={k: conv(v) for k, v in batch.observation.items()},
        action=conv(batch.action),
        reward=conv(batch.reward),
        discount=conv(batch.discount),
        next_observation={k: conv(v) for k, v in batch.next_observation.items()},
    )


_JITTED_STEPS: dict = {}
_JITTED_MULTI_STEPS: dict = {}


def jitted_sgd_steps(networks: DMPONetworks, config: DMPOConfig, mirror: MirrorSpec | None = None):
    """``jax.jit(sgd_steps)``, shared like :func:`jitted_sgd_step` (it compiles once per number of steps)."""
    key = (config, networks.spec.key(), networks.action_dim, mirror.key() if mirror is not None else None)
    if key not in _JITTED_MULTI_STEPS:
        _JITTED_MULTI_STEPS[key] = jax.jit(functools.partial(sgd_steps, networks, config, mirror=mirror),
                                           donate_argnums=0)
    return _JITTED_MULTI_STEPS[key]


def jitted_sgd_step(networks: DMPONetworks, config: DMPOConfig, mirror: MirrorSpec | None = None):
    """``jax.jit(sgd_step)`` for these networks and config, shared by learners built alike (compiling it costs
    seconds to a minute on a small CPU; tests and restarts build many learners). The state is donated so XLA
    updates parameters and optimiser moments in place."""
    key = (config, networks.spec.key(), networks.action_dim, mirror.key() if mirror is not None else None)
    if key not in _JITTED_STEPS:
        _JITTED_STEPS[key] = jax.jit(functools.partial(sgd_step, networks, config, mirror=mirror), donate_argnums=0)
    return _JITTED_STEPS[key]


class DMPOLearner:
    """Owns the train state. ``step`` runs the jitted ``sgd_step``; ``get_weights`` hands actors their part."""

    def __init__(self, networks: DMPONetworks, config: DMPOConfig, seed: int, mirror: MirrorSpec | None = None):
        if config.mirror_probability > 0 and mirror is None:
            raise ConfigError("mirror_probability", config.mirror_probability,
                              "0 for an environment without a left-right mirror (the OP3 court has one)")
        self.networks, self.config = networks, config
        self._state = init_state(networks, config, jax.random.PRNGKey(seed))
        self._step = jitted_sgd_step(networks, config, mirror)
        self._steps = jitted_sgd_steps(networks, config, mirror)
        # XLA on CPU runs convolutions inside a loop (the scan of ``sgd_steps``) about ten times slower than the
        # same convolutions outside one (vision learner, batch 32: ~1 s of CPU per step against ~0.1 s; unrolling
        # the scan restores the speed but compiles for minutes). So on CPU an image learner takes its chunk of
        # steps one jitted call at a time — the same updates; only the per-call overhead, small beside its
        # convolutions, is paid per step. Proprio-only networks, and every network on an accelerator, scan.
        self._scan = not (networks.spec.image_keys and jax.default_backend() == "cpu")
        self._weights_cache: tuple[int, Any] | None = None

    @property
    def state(self) -> TrainState:
        return self._state

    @property
    def sgd_steps(self) -> int:
        """Applied updates (skipped ones are not counted; see ``skipped_updates``)."""
        return int(self._state.steps)

    @property
    def skipped_updates(self) -> int:
        return int(self._state.skipped)

    def step(self, batch: Batch, reach: float = 1.0) -> dict[str, float]:
        """One step; ``reach``: the box the actors' actions are clipped to now (see :func:`dmpo_losses`)."""
        self._state, metrics = self._step(self._state, _as_jax_batch(batch), reach=np.float32(reach))
        return {k: float(v) for k, v in jax.device_get(metrics).items()}

    def step_many(self, batches: list[Batch], reach: float = 1.0) -> dict[str, float]:
        """``len(batches)`` steps in one jitted call (see :func:`sgd_steps`); metrics averaged over them."""
        if len(batches) == 1:
            return self.step(batches[0], reach)
        reach = np.float32(reach)
        if not self._scan:  # the same steps and the same averaged metrics as sgd_steps, one call each (see __init__)
            per_step = []
            for batch in batches:
                self._state, metrics = self._step(self._state, _as_jax_batch(batch), reach=reach)
                per_step.append(metrics)
            return {k: float(v) for k, v in jax.device_get(_stacked_chunk_metrics(per_step)).items()}
        self._state, metrics = self._steps(self._state, _as_jax_batch(stack_batches(batches)), reach=reach)
        return {k: float(v) for k, v in jax.device_get(metrics).items()}

    def get_weights(self) -> tuple[int, Any]:
        """(version, {"encoder", "policy"} as numpy). The version is the applied-step count: it changes exactly
        when the parameters do."""
        version = self.sgd_steps
        if self._weights_cache is None or self._weights_cache[0] != version:
            actor_params = {"encoder": self._state.params["encoder"], "policy": self._state.params["policy"]}
            self._weights_cache = (version, jax.tree.map(np.array, jax.device_get(actor_params)))
        return self._weights_cache

    def state_dict(self) -> dict:
        """Everything needed to resume exactly: params, targets, duals, optimiser states, counters, rng key — as
        nested dicts of numpy arrays (flax serialisation), plus python ints for the counters."""
        d = flax.serialization.to_state_dict(jax.tree.map(np.array, jax.device_get(self._state)))
        d["sgd_steps"], d["skipped_updates"] = self.sgd_steps, self.skipped_updates
        return d

    def load_state_dict(self, d: dict) -> None:
        d = {k: v for k, v in d.items() if k not in ("sgd_steps", "skipped_updates")}
        restored = flax.serialization.from_state_dict(self._state, d)
        # from_state_dict checks the tree structure; check shapes too so a checkpoint of another network fails here.
        for ref, new in zip(jax.tree.leaves(self._state), jax.tree.leaves(restored)):
            if np.shape(ref) != np.shape(new):
                raise ValueError(f"checkpoint does not match this network: shape {np.shape(new)} != {np.shape(ref)}")
        self._state = jax.tree.map(lambda ref, x: jnp.asarray(x, dtype=jnp.asarray(ref).dtype), self._state, restored)
        self._weights_cache = None

    def start_from(self, d: dict) -> None:
        """Begin from another run's state (``--init-from``, fine-tuning): its parameters, target networks, duals and
        optimiser moments; the update counters start at 0 and the random key stays this learner's own, so this
        run counts its own steps and does not replay the other run's sampling noise."""
        own_key = self._state.key
        self.load_state_dict(d)
        zero = jnp.zeros_like(self._state.steps)
        self._state = self._state._replace(steps=zero, skipped=jnp.zeros_like(self._state.skipped), key=own_key)
        self._weights_cache = None
