"""DMPO (distributional MPO) in JAX: the paper's learning algorithm.

    from wildwalk.agents.dmpo import DMPOConfig, DMPOAgent
    agent = DMPOAgent(DMPOConfig(), observation_space, action_space, seed=0)
    metrics = agent.learner.step(batch)
    policy = agent.make_policy(); action = policy.act(obs, rng, deterministic=False)
"""

from wildwalk.agents.dmpo.acting import DMPOPolicy
from wildwalk.agents.dmpo.agent import DMPOAgent
from wildwalk.agents.dmpo.config import DMPOConfig
from wildwalk.agents.dmpo.learner import DMPOLearner

__all__ = ["DMPOAgent", "DMPOConfig", "DMPOLearner", "DMPOPolicy"]
