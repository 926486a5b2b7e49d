"""DMPOAgent: builds the networks for an environment's spaces, the learner, and cheap actor-side policies."""

from __future__ import annotations

import gymnasium
import numpy as np

from wildwalk.agents.dmpo.acting import DMPOPolicy
from wildwalk.agents.dmpo.config import DMPOConfig
from wildwalk.agents.dmpo.learner import DMPOLearner
from wildwalk.agents.dmpo.networks import make_networks
from wildwalk.types import MirrorSpec


class DMPOAgent:
    def __init__(self, config: DMPOConfig, observation_space: gymnasium.spaces.Dict,
                 action_space: gymnasium.spaces.Box, seed: int, mirror: MirrorSpec | None = None):
        if not isinstance(action_space, gymnasium.spaces.Box) or len(action_space.shape) != 1:
            raise TypeError(f"DMPO needs a 1-D Box action space, got {action_space!r}")
        if not (np.all(action_space.low >= -1.0) and np.all(action_space.high <= 1.0)):
            raise ValueError("DMPO assumes actions normalised to [-1, 1]; wrap the env with "
                             f"gymnasium.wrappers.RescaleAction(env, -1, 1) (got low={action_space.low}, "
                             f"high={action_space.high})")
        self.config = config
        self.observation_space, self.action_space = observation_space, action_space
        self.networks = make_networks(config, observation_space, int(action_space.shape[0]))
        self.learner = DMPOLearner(self.networks, config, seed, mirror)

    def make_policy(self) -> DMPOPolicy:
        """A new actor-side policy holding the learner's current weights."""
        version, params = self.learner.get_weights()
        return DMPOPolicy.from_networks(self.networks, version, params)
