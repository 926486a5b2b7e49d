"""DMPO networks (Flax linen): image encoder, Gaussian policy, categorical critic (LayerNorm'd or CrossQ's
batch-renormalised one).

The paper's architecture (Fig. 2): a 3-block ResNet encodes the two most recent camera frames; its embedding is
concatenated with the proprioceptive observations and fed to separate policy and action-conditioned critic
networks. The three are separate modules with separate parameters so that the learner can give the encoder
gradients from the critic loss only (the policy sees ``stop_gradient`` of the embedding).

Observations are dicts. A key is an *image* when its array is uint8 with ``ndim >= 3`` per sample (e.g. ``(64, 64,
6)`` or ``(2, 64, 64, 3)``); all image keys go through the encoder, every other key is flattened and concatenated
as proprioception. ``vision``, ``pose`` and ``blind`` agents are this same code with different observation specs.
"""

from __future__ import annotations

import dataclasses
from typing import Mapping, Sequence

import flax.linen as nn
import gymnasium
import jax
import jax.numpy as jnp
import numpy as np

from wildwalk.agents.dmpo.config import DMPOConfig


@dataclasses.dataclass(frozen=True)
class ObservationSpec:
    """Which keys are images and which are proprioception; decided once from the observation space."""

    image_keys: tuple[str, ...]
    proprio_keys: tuple[str, ...]
    shapes: Mapping[str, tuple[int, ...]]
    dtypes: Mapping[str, np.dtype]

    @classmethod
    def from_space(cls, space: gymnasium.spaces.Dict) -> "ObservationSpec":
        if not isinstance(space, gymnasium.spaces.Dict):
            raise TypeError(f"DMPO expects a gymnasium.spaces.Dict observation space, got {space!r}; "
                            "wrap a Box environment's observation as {'proprio': obs}")
        image, proprio, shapes, dtypes = [], [], {}, {}
        for key in sorted(space.spaces):
            sub = space.spaces[key]
            shapes[key], dtypes[key] = tuple(sub.shape), np.dtype(sub.dtype)
            (image if is_image(sub.dtype, len(sub.shape)) else proprio).append(key)
        return cls(tuple(image), tuple(proprio), shapes, dtypes)

    def key(self) -> tuple:
        """A hashable summary: equal keys mean the same networks can be used."""
        return tuple((k, self.shapes[k], self.dtypes[k].str, k in self.image_keys) for k in sorted(self.shapes))

    def zeros(self, batch: int) -> dict[str, np.ndarray]:
        """A dummy batch, for initialising parameters and for compiling ahead of the first real batch."""
        return {k: np.zeros((batch, *self.shapes[k]), self.dtypes[k]) for k in self.shapes}


def is_image(dtype, ndim_per_sample: int) -> bool:
    return np.dtype(dtype) == np.uint8 and ndim_per_sample >= 3


def images_to_hwc(x: jax.Array) -> jax.Array:
    """(B, ..., H, W, C) uint8 -> (B, H, W, prod(...) * C) float32 in [0, 1]: stacked frames become channels."""
    if x.ndim > 4:  # (B, T, H, W, C) -> (B, H, W, T*C)
        lead = x.shape[1:-3]
        x = jnp.moveaxis(x.reshape(x.shape[0], -1, *x.shape[-3:]), 1, 3)
        x = x.reshape(*x.shape[:3], int(np.prod(lead)) * x.shape[-1])
    return x.astype(jnp.float32) * (1.0 / 255.0)


class ResidualBlock(nn.Module):
    channels: int

    @nn.compact
    def __call__(self, x):
        y = nn.relu(x)
        y = nn.Conv(self.channels, (3, 3))(y)
        y = nn.relu(y)
        y = nn.Conv(self.channels, (3, 3))(y)
        return x + y


def space_to_depth(x: jax.Array, factor: int) -> jax.Array:
    """(B, H, W, C) -> (B, H/f, W/f, f*f*C): lossless, and every later conv runs on f*f fewer pixels."""
    pad_h, pad_w = -x.shape[1] % factor, -x.shape[2] % factor
    if pad_h or pad_w:
        x = jnp.pad(x, ((0, 0), (0, pad_h), (0, pad_w), (0, 0)), mode="edge")
    b, h, w, c = x.shape
    x = x.reshape(b, h // factor, factor, w // factor, factor, c).transpose(0, 1, 3, 2, 4, 5)
    return x.reshape(b, h // factor, w // factor, factor * factor * c)


def max_pool_2x2(x: jax.Array) -> jax.Array:
    """Non-overlapping 2x2 max-pool as reshape + max. IMPALA uses an overlapping 3x3/2 pool; on XLA's CPU backend
    its gradient (select-and-scatter) took about a third of the encoder's forward+backward time; this one's
    gradient is elementwise."""
    if x.shape[1] % 2 or x.shape[2] % 2:  # odd sizes: repeat the last row/column
        x = jnp.pad(x, ((0, 0), (0, x.shape[1] % 2), (0, x.shape[2] % 2), (0, 0)), mode="edge")
    b, h, w, c = x.shape
    return x.reshape(b, h // 2, 2, w // 2, 2, c).max(axis=(2, 4))


class ImpalaResNet(nn.Module):
    """IMPALA's ResNet: per stage conv 3x3 -> max-pool /2 -> residual blocks; then a dense embedding.

    ``stem`` decides what happens to the image first: "space_to_depth" folds each ``stem_factor`` x
    ``stem_factor`` patch into channels (keeps every pixel; 64x64x6 -> 32x32x24), "avg_pool" averages it away,
    "none" runs the ResNet at full resolution. Encoder forward+backward, batch 32 of 64x64x6, channels
    (16, 32, 32), on the 2-core dev machine: full resolution with IMPALA's 3x3 pool 150 ms, with the 2x2 pool
    105 ms; space_to_depth 35 ms; avg_pool 23 ms. Forward only: 34 / 8 / 8 ms.
    """

    channels: Sequence[int] = (16, 32, 32)
    res_blocks: int = 2
    embedding: int = 256
    stem: str = "space_to_depth"
    stem_factor: int = 2

    @nn.compact
    def __call__(self, x):  # (B, H, W, C) float32
        if self.stem == "space_to_depth":
            x = space_to_depth(x, self.stem_factor)
        elif self.stem == "avg_pool":
            x = nn.avg_pool(x, (self.stem_factor,) * 2, (self.stem_factor,) * 2)
        for ch in self.channels:
            x = nn.Conv(ch, (3, 3))(x)
            x = max_pool_2x2(x)
            for _ in range(self.res_blocks):
                x = ResidualBlock(ch)(x)
        x = nn.relu(x).reshape(x.shape[0], -1)
        return nn.relu(nn.Dense(self.embedding)(x))


class Encoder(nn.Module):
    """Observation dict -> feature vector: [ResNet(images), flattened proprioception].

    With no image keys it has no parameters and only flattens (the blind and pose agents).
    """

    spec: ObservationSpec
    channels: Sequence[int]
    res_blocks: int
    embedding: int
    stem: str
    stem_factor: int

    @nn.compact
    def __call__(self, obs: Mapping[str, jax.Array]) -> jax.Array:
        parts = []
        if self.spec.image_keys:
            images = jnp.concatenate([images_to_hwc(obs[k]) for k in self.spec.image_keys], axis=-1)
            parts.append(ImpalaResNet(self.channels, self.res_blocks, self.embedding, self.stem, self.stem_factor)(images))
        for k in self.spec.proprio_keys:
            v = obs[k]
            parts.append(v.reshape(v.shape[0], -1).astype(jnp.float32))
        return jnp.concatenate(parts, axis=-1)


class LayerNormMLP(nn.Module):
    """Acme's LayerNormMLP: dense -> LayerNorm -> tanh, then ELU layers. The normalised first layer makes the
    networks insensitive to the scale of raw proprioceptive inputs.

    ``first`` lets a caller supply the first layer's pre-activation (see CategoricalCritic)."""

    hidden: Sequence[int]
    # LayerNorm after every dense layer, not only the first: what keeps a critic trained many times per sample
    # from over-estimating (high update-to-data ratios: DroQ, "A Walk in the Park", BRO).
    norm_every_layer: bool = False
    # Dropout on every dense layer's output, before its LayerNorm (DroQ, Hiraoka et al. 2022: a cheap stand-in
    # for REDQ's critic ensemble that keeps high update-to-data ratios from over-fitting the replay). 0 = none.
    dropout: float = 0.0

    @nn.compact
    def __call__(self, x=None, first=None, deterministic: bool = True):
        drop = lambda h: h if self.dropout == 0.0 else nn.Dropout(self.dropout)(h, deterministic)  # noqa: E731
        h = nn.Dense(self.hidden[0])(x) if first is None else first
        x = jnp.tanh(nn.LayerNorm()(drop(h)))
        for width in self.hidden[1:]:
            h = drop(nn.Dense(width)(x))
            x = nn.elu(nn.LayerNorm()(h) if self.norm_every_layer else h)
        return x


class GaussianPolicy(nn.Module):
    """features -> (mean, std) of a diagonal Gaussian. The mean is not squashed: MPO's action penalisation keeps
    it inside [-1, 1], and actors clip samples."""

    action_dim: int
    hidden: Sequence[int]
    init_std: float = 0.5
    min_std: float = 1e-6

    @nn.compact
    def __call__(self, features):
        x = LayerNormMLP(self.hidden)(features)
        init = nn.initializers.variance_scaling(1e-4, "fan_in", "truncated_normal")  # start near mean 0
        mean = nn.Dense(self.action_dim, kernel_init=init)(x)
        pre_std = nn.Dense(self.action_dim, kernel_init=init)(x)
        std = jax.nn.softplus(pre_std) * (self.init_std / jax.nn.softplus(0.0)) + self.min_std
        return mean, std


class CategoricalCritic(nn.Module):
    """(features, action) -> logits over ``num_atoms`` returns (the distributional critic of C51 / DMPO).

    ``features`` is (B, F); ``action`` is (B, A) or (N, B, A) for N actions per state. The first layer is
    W·[f, a] + b written as (W_f·f + b) + W_a·a, so with N actions per state the large feature product is computed
    once per state instead of N times — identical maths, ~40% less work for the learner's 20 samples per state.
    """

    num_atoms: int
    hidden: Sequence[int]
    norm_every_layer: bool = False
    dropout: float = 0.0  # see LayerNormMLP; active only when called with deterministic=False and a "dropout" rng

    @nn.compact
    def __call__(self, features, action, deterministic: bool = True):
        # Score what would be executed: actors clip to [-1, 1], so replay holds only in-range actions, while the
        # E-step's samples from the (unsquashed) policy are often outside. Unclipped, the critic extrapolates
        # there — linearly, often upwards — and MPO chases that fiction (seen on the OP3: policy means past ±5).
        # Acme's DMPO does the same (CriticMultiplexer with ClipToSpec on the action).
        action = jnp.clip(action, -1.0, 1.0)
        first = nn.Dense(self.hidden[0], name="first_features")(features) + nn.Dense(
            self.hidden[0], use_bias=False, name="first_action")(action)
        x = LayerNormMLP(self.hidden, self.norm_every_layer, self.dropout)(first=first, deterministic=deterministic)
        init = nn.initializers.variance_scaling(0.01, "fan_in", "truncated_normal")  # near-uniform at the start
        return nn.Dense(self.num_atoms, kernel_init=init)(x)


class CriticEnsemble(nn.Module):
    """``num_critics`` :class:`CategoricalCritic` s as one module: their parameters stacked on a leading axis (each
    member its own initialisation and dropout), one vmapped forward pass. (features, action) -> logits
    (num_critics, ..., num_atoms). The learner's pessimistic bootstrap (see ``DMPOConfig.num_critics``) chooses
    among the members; every other reader of a critic takes their mean (:meth:`DMPONetworks.critic_value`)."""

    num_critics: int
    num_atoms: int
    hidden: Sequence[int]
    norm_every_layer: bool = False
    dropout: float = 0.0

    @nn.compact
    def __call__(self, features, action, deterministic: bool = True):
        members = nn.vmap(CategoricalCritic, variable_axes={"params": 0}, split_rngs={"params": True, "dropout": True},
                          in_axes=None, out_axes=0, axis_size=self.num_critics)
        return members(self.num_atoms, self.hidden, self.norm_every_layer, self.dropout, name="members")(
            features, action, deterministic)


class JointBatchRenorm(nn.Module):
    """Batch Renormalization (Ioffe 2017) with its statistics pooled over several arrays, each weighing the same.

    CrossQ's critic normalises one joint batch of (o, a) pairs and (o', a' ~ π) pairs, so that its statistics
    cover both the replay's actions and the policy's, and the bootstrap at o' is normalised like the prediction at
    o. DMPO scores N policy samples per o' against one replay action per o, so the two arrays differ N-fold in
    rows: pooled row by row the statistics would be the policy's alone; pooled part by part they are CrossQ's
    half-and-half. Written by hand because Flax has batch norm but neither renormalisation nor weighted parts.

    ``parts``: arrays (..., F) normalised over every axis but the last. ``train``: use (and update the running
    averages with) the pooled batch statistics; otherwise normalise with the running averages. ``renorm`` (traced,
    0 or 1): 0 is plain batch norm (r = 1, d = 0), the warm-up while the running averages are still poor.
    """

    momentum: float = 0.01  # running average ← running average + momentum · (batch statistic − running average)
    epsilon: float = 1e-3
    r_max: float = 3.0
    d_max: float = 5.0

    @nn.compact
    def __call__(self, parts: Sequence[jax.Array], train: bool = False, renorm: jax.Array | float = 1.0):
        width = parts[0].shape[-1]
        ra_mean = self.variable("batch_stats", "mean", lambda: jnp.zeros((width,), jnp.float32))
        ra_var = self.variable("batch_stats", "var", lambda: jnp.ones((width,), jnp.float32))
        scale = self.param("scale", nn.initializers.ones, (width,))
        bias = self.param("bias", nn.initializers.zeros, (width,))
        if not train or self.is_initializing():
            mean, std = ra_mean.value, jnp.sqrt(ra_var.value + self.epsilon)
            return [(x - mean) / std * scale + bias for x in parts]
        leading = lambda x: tuple(range(x.ndim - 1))  # noqa: E731
        mean = sum(jnp.mean(x, axis=leading(x)) for x in parts) / len(parts)
        var = sum(jnp.mean(jnp.square(x - mean), axis=leading(x)) for x in parts) / len(parts)
        std = jnp.sqrt(var + self.epsilon)
        sg = jax.lax.stop_gradient
        ra_std = jnp.sqrt(ra_var.value + self.epsilon)
        r = sg(jnp.clip(std / ra_std, 1.0 / self.r_max, self.r_max))
        d = sg(jnp.clip((mean - ra_mean.value) / ra_std, -self.d_max, self.d_max))
        r, d = 1.0 + renorm * (r - 1.0), renorm * d
        ra_mean.value = ra_mean.value + self.momentum * (sg(mean) - ra_mean.value)
        ra_var.value = ra_var.value + self.momentum * (sg(var) - ra_var.value)
        return [((x - mean) / std * r + d) * scale + bias for x in parts]


class BatchRenormCritic(nn.Module):
    """CrossQ's critic (Bhatt, Palenicek et al., ICLR 2024) with DMPO's categorical head: batch renormalisation of
    the inputs and after every hidden layer (dense -> ReLU -> renorm), learned without a target network.

    Called as ``critic(features, action)`` it scores with the running statistics (evaluation; what any reader of
    a checkpoint does). Called as ``critic(features, action, next_features, next_action, renorm=...)`` it is the
    learner's joint training pass and returns (logits at (o, a), logits at (o', a')); apply it with
    ``mutable=["batch_stats"]``. ``next_action`` may be (N, B, A): N samples per o', one part of the statistics.
    The first layer is factored as in :class:`CategoricalCritic` (per-feature normalisation of [f, a] is the same
    as normalising f and a apart)."""

    num_atoms: int
    hidden: Sequence[int]
    momentum: float = 0.01

    @nn.compact
    def __call__(self, features, action, next_features=None, next_action=None, renorm: jax.Array | float = 1.0):
        train = next_features is not None
        norm = lambda parts: JointBatchRenorm(self.momentum)(parts, train, renorm)  # noqa: E731
        # Actions as executed (see CategoricalCritic).
        f_parts = [features, next_features] if train else [features]
        a_parts = [jnp.clip(action, -1.0, 1.0)] + ([jnp.clip(next_action, -1.0, 1.0)] if train else [])
        first_features = nn.Dense(self.hidden[0], name="first_features")
        first_action = nn.Dense(self.hidden[0], use_bias=False, name="first_action")
        h = [nn.relu(first_features(f) + first_action(a)) for f, a in zip(norm(f_parts), norm(a_parts))]
        h = norm(h)
        for width in self.hidden[1:]:
            dense = nn.Dense(width)
            h = norm([nn.relu(dense(x)) for x in h])
        init = nn.initializers.variance_scaling(0.01, "fan_in", "truncated_normal")  # near-uniform at the start
        head = nn.Dense(self.num_atoms, kernel_init=init)
        logits = [head(x) for x in h]
        return tuple(logits) if train else logits[0]


@dataclasses.dataclass(frozen=True)
class DMPONetworks:
    """The three modules and the fixed critic support; built from a config and the environment's spaces."""

    spec: ObservationSpec
    action_dim: int
    encoder: Encoder
    policy: GaussianPolicy
    critic: CategoricalCritic | CriticEnsemble | BatchRenormCritic
    support: np.ndarray  # (num_atoms,) float32, the critic's atoms

    @property
    def num_critics(self) -> int:
        return self.critic.num_critics if isinstance(self.critic, CriticEnsemble) else 1

    def critic_value(self, critic_params: dict, features: jax.Array, action: jax.Array) -> jax.Array:
        """The critic's expected return at (features, action) — with an ensemble, the mean over its members (what
        the E-step scores with): (..., B) for action (..., B, A)."""
        logits = self.critic.apply(critic_params, features, action)
        values = jnp.sum(jax.nn.softmax(logits, axis=-1) * jnp.asarray(self.support), axis=-1)
        return values.mean(axis=0) if self.num_critics > 1 else values

    def init(self, key: jax.Array) -> dict:
        k_enc, k_pol, k_cri = jax.random.split(key, 3)
        obs = self.spec.zeros(1)
        enc = self.encoder.init(k_enc, obs)
        features = self.encoder.apply(enc, obs)
        pol = self.policy.init(k_pol, features)
        cri = self.critic.init(k_cri, features, jnp.zeros((1, self.action_dim)))
        return {"encoder": enc, "policy": pol, "critic": cri}


def make_networks(config: DMPOConfig, observation_space: gymnasium.spaces.Dict, action_dim: int) -> DMPONetworks:
    spec = ObservationSpec.from_space(observation_space)
    return DMPONetworks(
        spec=spec,
        action_dim=action_dim,
        encoder=Encoder(spec, tuple(config.encoder_channels), config.encoder_res_blocks, config.encoder_embedding,
                        config.encoder_stem, config.encoder_stem_factor),
        policy=GaussianPolicy(action_dim, tuple(config.policy_hidden), config.init_policy_std, config.min_policy_std),
        critic=(BatchRenormCritic(config.num_atoms, tuple(config.critic_hidden), config.batch_renorm_momentum)
                if config.critic_batch_renorm else
                CriticEnsemble(config.num_critics, config.num_atoms, tuple(config.critic_hidden),
                               config.critic_layer_norm, config.critic_dropout)
                if config.num_critics > 1 else
                CategoricalCritic(config.num_atoms, tuple(config.critic_hidden), config.critic_layer_norm,
                                  config.critic_dropout)),
        support=np.linspace(config.v_min, config.v_max, config.num_atoms, dtype=np.float32),
    )
