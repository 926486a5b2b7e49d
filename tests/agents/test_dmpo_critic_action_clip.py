"""The critic scores the action that would be executed: actors clip to [-1, 1], so an out-of-range sample must be
valued as its clipped version (else the critic extrapolates beyond what replay holds and MPO chases it)."""

import gymnasium
import jax
import numpy as np

from wildwalk.agents.dmpo import DMPOAgent, DMPOConfig

SPACE = gymnasium.spaces.Dict({"proprio": gymnasium.spaces.Box(-np.inf, np.inf, (5,), np.float32)})
ACTIONS = gymnasium.spaces.Box(-1.0, 1.0, (3,), np.float32)


def test_out_of_range_actions_are_valued_as_their_clipped_versions():
    agent = DMPOAgent(DMPOConfig(policy_hidden=(16,), critic_hidden=(16, 16)), SPACE, ACTIONS, seed=0)
    nets, params = agent.networks, agent.learner.state.params
    rng = np.random.default_rng(0)
    features = nets.encoder.apply(params["encoder"], {"proprio": rng.standard_normal((8, 5)).astype(np.float32)})
    # perturb the critic so that its output depends visibly on the action
    critic = jax.tree.map(lambda x: x + 0.3 * rng.standard_normal(x.shape).astype(x.dtype), params["critic"])
    actions = (3.0 * rng.standard_normal((4, 8, 3))).astype(np.float32)  # (N, B, A), most entries outside
    raw = np.asarray(nets.critic.apply(critic, features, actions))
    clipped = np.asarray(nets.critic.apply(critic, features, np.clip(actions, -1, 1)))
    np.testing.assert_allclose(raw, clipped, rtol=1e-6, atol=1e-6)
    inside = np.asarray(nets.critic.apply(critic, features, np.zeros((8, 3), np.float32)))
    assert not np.allclose(inside, clipped[0], atol=1e-3)  # the action does matter
