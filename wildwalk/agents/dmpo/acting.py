"""Actor-side policy inference. Knows only the encoder and the policy network — no critic, no learner state — so
an actor process (or a robot's onboard computer) needs nothing else.

Exploration noise is drawn on the host from the caller's ``np.random.Generator``, so an actor's randomness is
reproducible from its own seed and independent of JAX's key handling; the jitted function only computes
``clip(mean + std * noise, -1, 1)`` for a batch of one.
"""

from __future__ import annotations

from typing import Any, Mapping

import jax
import jax.numpy as jnp
import numpy as np

from wildwalk.agents.dmpo.networks import DMPONetworks, Encoder, GaussianPolicy, ObservationSpec


class DMPOPolicy:
    @classmethod
    def from_networks(cls, networks: DMPONetworks, version: int, params: Any) -> DMPOPolicy:
        """The policy of ``networks`` (only its encoder and policy network are used) holding ``params``."""
        return cls(networks.spec, networks.encoder, networks.policy, version, params)

    def __init__(self, spec: ObservationSpec, encoder: Encoder, policy: GaussianPolicy, version: int, params: Any):
        self._spec = spec
        self._action_dim = policy.action_dim

        def act(params, obs, noise):
            features = encoder.apply(params["encoder"], obs)
            mean, std = policy.apply(params["policy"], features)
            return jnp.clip(mean[0] + std[0] * noise, -1.0, 1.0)

        self._act = jax.jit(act)
        self.version = -1
        self._params = None
        self.update(version, params)

    def update(self, version: int, params: Any) -> None:
        """Install new weights ({"encoder", "policy"}, numpy or jax); copied to the device once, here."""
        self._params = jax.device_put(params)
        self.version = int(version)

    def act(self, observation: Mapping[str, np.ndarray], rng: np.random.Generator | int,
            deterministic: bool = False) -> np.ndarray:
        """One observation (no batch axis) -> action (A,) float32 in [-1, 1]. ``deterministic`` returns the mean
        (evaluation); otherwise a sample from the diagonal Gaussian."""
        obs = {}
        for k, shape in self._spec.shapes.items():
            if k not in observation:
                raise KeyError(f"observation lacks key {k!r}; expected keys {sorted(self._spec.shapes)}")
            x = np.asarray(observation[k])
            if x.shape != shape:
                raise ValueError(f"observation {k!r} has shape {x.shape}, expected {shape}")
            obs[k] = (x if x.dtype == np.uint8 else x.astype(np.float32, copy=False))[None]
        if deterministic:
            noise = np.zeros(self._action_dim, np.float32)
        else:
            # a generator, or anything with its standard_normal (wildwalk.exploration.ColoredNoise), or a seed
            gen = rng if hasattr(rng, "standard_normal") else np.random.default_rng(rng)
            noise = gen.standard_normal(self._action_dim, dtype=np.float32)
        return np.asarray(self._act(self._params, obs, noise), dtype=np.float32)
