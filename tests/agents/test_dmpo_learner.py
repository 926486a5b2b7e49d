"""The DMPO learner step, networks and actor-side policy: gradients go where they should, bad batches are
skipped, targets are copied on schedule, checkpoints restore exactly, and the public API behaves as documented."""

from __future__ import annotations

import gymnasium
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from wildwalk.agents.dmpo import DMPOAgent, DMPOConfig
from wildwalk.agents.dmpo.learner import dmpo_losses
from wildwalk.errors import ConfigError
from wildwalk.types import Batch

# Small networks so each test compiles in seconds; the code paths are the full-size ones.
SMALL = DMPOConfig(encoder_channels=(4, 8), encoder_res_blocks=1, encoder_embedding=16, policy_hidden=(16, 16),
                   critic_hidden=(16, 16), num_samples=4, v_min=-10.0, v_max=10.0)
A = 3


def vision_space(image_shape=(16, 16, 6)):
    return gymnasium.spaces.Dict({
        "pixels": gymnasium.spaces.Box(0, 255, image_shape, np.uint8),
        "proprio": gymnasium.spaces.Box(-np.inf, np.inf, (5,), np.float32),
    })


BLIND = gymnasium.spaces.Dict({"proprio": gymnasium.spaces.Box(-np.inf, np.inf, (5,), np.float32)})
ACTIONS = gymnasium.spaces.Box(-1.0, 1.0, (A,), np.float32)


def make_batch(space, b=8, seed=0, reward=None) -> Batch:
    rng = np.random.default_rng(seed)

    def obs():
        return {k: rng.integers(0, 256, (b, *s.shape), dtype=np.uint8) if s.dtype == np.uint8
                else rng.standard_normal((b, *s.shape)).astype(np.float32) for k, s in space.spaces.items()}

    r = rng.standard_normal(b).astype(np.float32) if reward is None else np.asarray(reward, np.float32)
    return Batch(obs(), rng.uniform(-1, 1, (b, A)).astype(np.float32), r, np.full(b, 0.9, np.float32), obs())


def tree_equal(a, b) -> bool:
    return all(np.array_equal(np.asarray(x), np.asarray(y)) for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)))


def test_encoder_gets_gradient_from_critic_loss_only():
    agent = DMPOAgent(SMALL, vision_space(), ACTIONS, seed=0)
    agent.learner.step(make_batch(vision_space(), seed=1))  # one step so no layer sits at its initial zeros
    state = agent.learner.state
    batch = make_batch(vision_space(), seed=2)
    key = jax.random.PRNGKey(0)

    def part(name):
        return lambda params: dmpo_losses(agent.networks, SMALL, params, state.duals, state.target_params, batch,
                                          key)[0][name]

    g_policy = jax.jit(jax.grad(part("policy")))(state.params)  # jit: compiling beats op-by-op autodiff here
    g_critic = jax.jit(jax.grad(part("critic")))(state.params)
    norm = lambda tree: float(sum(jnp.sum(jnp.square(x)) for x in jax.tree.leaves(tree)))  # noqa: E731
    assert norm(g_policy["encoder"]) == 0.0  # the policy sees stop_gradient(embedding)
    assert norm(g_critic["encoder"]) > 0.0  # the critic trains the encoder
    assert norm(g_policy["policy"]) > 0.0 and norm(g_policy["critic"]) == 0.0
    assert norm(g_critic["critic"]) > 0.0 and norm(g_critic["policy"]) == 0.0


def test_non_finite_batch_is_skipped_without_touching_params():
    agent = DMPOAgent(SMALL, vision_space(), ACTIONS, seed=0)
    learner = agent.learner
    learner.step(make_batch(vision_space(), seed=1))
    before = learner.state_dict()
    version_before = learner.get_weights()[0]
    bad = make_batch(vision_space(), seed=2, reward=[np.nan] + [0.0] * 7)
    metrics = learner.step(bad)
    after = learner.state_dict()
    assert metrics["skipped_updates"] == 1 and metrics["update_applied"] == 0
    assert learner.skipped_updates == 1 and learner.sgd_steps == 1
    for key in ("params", "target_params", "duals", "opt_state", "steps"):
        assert tree_equal(before[key], after[key]), key
    assert learner.get_weights()[0] == version_before
    # An infinite observation is caught too, and a good batch afterwards trains normally.
    inf_batch = make_batch(vision_space(), seed=3)
    inf_batch.observation["proprio"][0, 0] = np.inf
    assert learner.step(inf_batch)["skipped_updates"] == 2
    metrics = learner.step(make_batch(vision_space(), seed=4))
    assert metrics["update_applied"] == 1 and learner.sgd_steps == 2
    assert all(np.isfinite(v) for v in metrics.values())
    assert not tree_equal(before["params"], learner.state_dict()["params"])


def test_target_networks_follow_their_own_periods():
    config = SMALL.replace(target_policy_update_period=2, target_critic_update_period=3)
    agent = DMPOAgent(config, BLIND, ACTIONS, seed=0)
    learner = agent.learner
    initial = learner.state_dict()["params"]
    seen = []
    for i in range(3):
        learner.step(make_batch(BLIND, seed=i))
        s = learner.state_dict()
        seen.append(s)
    # after step 1: both targets still initial; step 2: policy target = online; step 3: critic target = online.
    assert tree_equal(seen[0]["target_params"]["policy"], initial["policy"])
    assert tree_equal(seen[0]["target_params"]["critic"], initial["critic"])
    assert tree_equal(seen[1]["target_params"]["policy"], seen[1]["params"]["policy"])
    assert not tree_equal(seen[1]["target_params"]["critic"], seen[1]["params"]["critic"])
    assert tree_equal(seen[1]["target_params"]["critic"], initial["critic"])
    assert tree_equal(seen[2]["target_params"]["critic"], seen[2]["params"]["critic"])
    assert tree_equal(seen[2]["target_params"]["policy"], seen[1]["params"]["policy"])


def test_state_dict_round_trip_resumes_exactly():
    a = DMPOAgent(SMALL, vision_space(), ACTIONS, seed=0)
    a.learner.step(make_batch(vision_space(), seed=1))
    saved = a.learner.state_dict()
    assert saved["sgd_steps"] == 1 and isinstance(saved["sgd_steps"], int)
    next_batch = make_batch(vision_space(), seed=2)
    m_a = a.learner.step(next_batch)

    b = DMPOAgent(SMALL, vision_space(), ACTIONS, seed=123)  # another seed: everything must come from `saved`
    b.learner.load_state_dict(saved)
    assert b.learner.sgd_steps == 1
    m_b = b.learner.step(next_batch)
    assert m_a == m_b
    assert tree_equal(a.learner.state_dict()["params"], b.learner.state_dict()["params"])

    other = DMPOAgent(SMALL.replace(policy_hidden=(8, 8)), vision_space(), ACTIONS, seed=0)
    with pytest.raises(ValueError):
        other.learner.load_state_dict(saved)


def test_duals_stay_positive_and_bounded_below():
    config = SMALL.replace(dual_learning_rate=10.0, init_temperature=1e-3, init_alpha_mean=1e-3)
    agent = DMPOAgent(config, BLIND, ACTIONS, seed=0)
    for i in range(30):
        metrics = agent.learner.step(make_batch(BLIND, seed=i))
    duals = agent.learner.state_dict()["duals"]
    assert all(np.all(np.asarray(v) >= config.min_dual_param) for v in duals.values())
    assert metrics["temperature"] > 0 and metrics["alpha_mean"] > 0 and metrics["skipped_updates"] == 0


def test_metrics_cover_the_documented_names():
    agent = DMPOAgent(SMALL, BLIND, ACTIONS, seed=0)
    metrics = agent.learner.step(make_batch(BLIND))
    for name in ("critic_loss", "policy_loss", "temperature", "alpha_mean", "alpha_std", "kl_mean", "kl_mean_bound",
                 "kl_std", "kl_std_bound", "kl_nonparametric", "policy_std", "q_mean", "q_min", "q_max",
                 "grad_norm_policy", "grad_norm_critic", "skipped_updates"):
        assert name in metrics and isinstance(metrics[name], float), name
    assert agent.learner.sgd_steps == 1


@pytest.mark.parametrize("image_shape", [(16, 16, 6), (2, 16, 16, 3), (15, 17, 3)])
def test_policy_acts_in_bounds(image_shape):
    space = vision_space(image_shape)
    policy = DMPOAgent(SMALL, space, ACTIONS, seed=0).make_policy()
    assert policy.version == 0
    obs = {k: v[0] for k, v in make_batch(space, b=1).observation.items()}
    a = policy.act(obs, np.random.default_rng(0), deterministic=False)
    assert a.shape == (A,) and a.dtype == np.float32 and np.all(np.abs(a) <= 1.0)
    np.testing.assert_array_equal(policy.act(obs, 7, False), policy.act(obs, 7, False))  # int seed: repeatable
    mean = policy.act(obs, 0, deterministic=True)
    np.testing.assert_array_equal(mean, policy.act(obs, 1, deterministic=True))
    samples = np.stack([policy.act(obs, np.random.default_rng(i), False) for i in range(200)])
    assert samples.std(0).min() > 0.1  # init std 0.5: actors explore
    with pytest.raises(KeyError):
        policy.act({"proprio": obs["proprio"]}, 0, True)


def test_policy_follows_weight_updates():
    space = vision_space()
    agent = DMPOAgent(SMALL, space, ACTIONS, seed=0)
    policy = agent.make_policy()
    obs = {k: v[0] for k, v in make_batch(space, b=1).observation.items()}
    mean = policy.act(obs, 0, deterministic=True)
    for i in range(3):
        agent.learner.step(make_batch(space, seed=i))
    version, params = agent.learner.get_weights()
    assert version == 3 and isinstance(jax.tree.leaves(params)[0], np.ndarray)
    assert set(params) == {"encoder", "policy"}  # actors get no critic
    assert agent.learner.get_weights()[0] == version  # no change, no new version
    policy.update(version, params)
    assert policy.version == 3
    assert not np.array_equal(mean, policy.act(obs, 0, deterministic=True))


def test_rejects_unnormalised_actions_and_bad_config():
    with pytest.raises(ValueError, match="RescaleAction"):
        DMPOAgent(SMALL, BLIND, gymnasium.spaces.Box(-2.0, 2.0, (1,), np.float32), seed=0)
    with pytest.raises(ConfigError, match="epsilon_mean"):
        DMPOConfig(epsilon_mean=-1.0)
    with pytest.raises(ConfigError, match="encoder_stem"):
        DMPOConfig(encoder_stem="bilinear")
    assert DMPOConfig(policy_hidden=[8, 8]).policy_hidden == (8, 8)  # lists from JSON become tuples


def test_several_steps_in_one_call_are_the_same_updates_as_one_by_one():
    """``step_many`` (a lax.scan over stacked batches) must be exactly the learner of ``step`` in a loop: same
    parameters, targets, duals, optimiser state and counters afterwards (target copies fall inside the chunk)."""
    metrics = step_one_by_one_and_chunked(SMALL.replace(target_policy_update_period=2, target_critic_update_period=3))
    assert np.isfinite(metrics["critic_loss"]) and metrics["skipped_updates"] == 0


def step_one_by_one_and_chunked(cfg: DMPOConfig, steps: int = 5) -> dict:
    """Two learners of one seed take the same batches, one ``step`` at a time and in one ``step_many``; asserts that
    they end in the same state and returns the chunk's metrics."""
    batches = [make_batch(BLIND, seed=s) for s in range(steps)]
    one = DMPOAgent(cfg, BLIND, ACTIONS, seed=3)
    for b in batches:
        one.learner.step(b)
    many = DMPOAgent(cfg, BLIND, ACTIONS, seed=3)
    metrics = many.learner.step_many(batches)
    assert many.learner.sgd_steps == one.learner.sgd_steps == steps
    for a, b in zip(jax.tree.leaves(one.learner.state), jax.tree.leaves(many.learner.state)):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=2e-5, atol=1e-6)
    return metrics


def test_an_image_learner_on_cpu_steps_its_chunks_one_call_at_a_time_with_the_scans_results():
    """On CPU an image learner does not scan (convolutions in a loop run ~10× slower there): its ``step_many`` runs
    the single-step call per batch, and must give what the scan gives — the same state afterwards and the same
    averaged metrics (``skipped_updates`` the last value)."""
    from wildwalk.agents.dmpo.learner import jitted_sgd_steps, stack_batches, _as_jax_batch

    space = vision_space()
    cfg = SMALL.replace(target_policy_update_period=2, target_critic_update_period=3)
    batches = [make_batch(space, seed=s) for s in range(4)]
    looped = DMPOAgent(cfg, space, ACTIONS, seed=5)
    assert jax.default_backend() != "cpu" or not looped.learner._scan
    metrics = looped.learner.step_many(batches)
    scanned = DMPOAgent(cfg, space, ACTIONS, seed=5)
    state, scan_metrics = jitted_sgd_steps(scanned.learner.networks, cfg)(
        scanned.learner.state, _as_jax_batch(stack_batches(batches)))
    assert looped.learner.sgd_steps == int(state.steps) == 4
    # XLA compiles the scan and the single step differently (float32 sums in another order, depending on the CPU's
    # vector units), and Adam turns a near-zero gradient's rounding into up to a whole step: so parameters agree to
    # a fifth of one Adam step (lr 1e-4), far below what a skipped, repeated or reordered batch would move them.
    for a, b in zip(jax.tree.leaves(state), jax.tree.leaves(looped.learner.state)):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=2e-5, atol=2e-5)
    assert metrics.keys() == scan_metrics.keys()
    for k, v in scan_metrics.items():
        np.testing.assert_allclose(metrics[k], float(v), rtol=1e-4, atol=1e-6, err_msg=k)


def test_critic_layer_norm_normalises_every_hidden_layer():
    """With ``critic_layer_norm`` every hidden layer of the critic has a LayerNorm (one per layer), without it only
    the first; the policy is the same either way."""
    def norms(params):
        return sum(any(getattr(k, "key", "").startswith("LayerNorm_") for k in path)
                   for path, _ in jax.tree_util.tree_flatten_with_path(params)[0]) // 2  # scale + bias

    cfg = SMALL.replace(critic_hidden=(16, 16, 16))
    plain = DMPOAgent(cfg, BLIND, ACTIONS, seed=0).learner.state.params
    normed = DMPOAgent(cfg.replace(critic_layer_norm=True), BLIND, ACTIONS, seed=0).learner.state.params
    assert norms(plain["critic"]) == 1 and norms(normed["critic"]) == 3
    assert norms(plain["policy"]) == norms(normed["policy"]) == 1


def test_critic_dropout_acts_only_while_the_critic_learns():
    """``critic_dropout`` (DroQ) drops units in the learner's critic passes, never in a deterministic one: with the
    same parameters, a deterministic pass equals the network without dropout, two dropout keys give two different
    outputs, and the learner's step with dropout differs from the one without but is reproducible from its seed.
    (Catches dropout left on at evaluation, or never switched on in the learner.)"""
    from wildwalk.agents.dmpo.networks import make_networks

    cfg = SMALL.replace(critic_dropout=0.5)
    nets, plain = make_networks(cfg, BLIND, A), make_networks(SMALL, BLIND, A)
    params = nets.init(jax.random.PRNGKey(0))
    feats = nets.encoder.apply(params["encoder"], nets.spec.zeros(4) | {"proprio": np.ones((4, 5), np.float32)})
    act = jnp.full((4, A), 0.3)
    det = nets.critic.apply(params["critic"], feats, act)
    np.testing.assert_array_equal(np.asarray(det), np.asarray(plain.critic.apply(params["critic"], feats, act)))
    drop = [nets.critic.apply(params["critic"], feats, act, deterministic=False, rngs={"dropout": jax.random.PRNGKey(k)})
            for k in (1, 2)]
    assert not np.allclose(drop[0], drop[1]) and not np.allclose(drop[0], det)

    batch = make_batch(BLIND, seed=4)
    after = {}
    for name, c in (("plain", SMALL), ("drop", cfg), ("drop again", cfg)):
        agent = DMPOAgent(c, BLIND, ACTIONS, seed=5)
        m = agent.learner.step(batch)
        assert np.isfinite(m["critic_loss"]) and m["skipped_updates"] == 0
        after[name] = np.concatenate([np.ravel(x) for x in jax.tree.leaves(agent.learner.state.params["critic"])])
    assert not np.allclose(after["plain"], after["drop"])
    np.testing.assert_array_equal(after["drop"], after["drop again"])


@pytest.mark.parametrize("rate", [-0.1, 1.0, True])
def test_critic_dropout_outside_zero_one_is_refused(rate):
    with pytest.raises(ConfigError, match="critic_dropout"):
        SMALL.replace(critic_dropout=rate)


def _adam_moments(opt_state) -> list[np.ndarray]:
    """The Adam first and second moments and step counts inside an optax chain's state, as numpy arrays."""
    out = []
    for part in jax.tree.leaves(opt_state, is_leaf=lambda x: hasattr(x, "mu")):
        if hasattr(part, "mu"):
            out += [np.asarray(x) for x in jax.tree.leaves((part.mu, part.nu, part.count))]
    return out


def test_periodic_reset_redraws_everything_learned_and_keeps_the_counters():
    """``reset_interval`` (primacy-bias resets): the steps before a reset are exactly those without resets; the
    reset after step 3 leaves the state a fresh ``init_state`` would have — parameters from the documented key,
    targets equal to them, duals at their initial values, Adam moments and counts at zero — with the update and
    skip counters and the random stream kept; learning then goes on from the fresh networks."""
    from wildwalk.agents.dmpo.learner import init_duals, reset_key

    batches = [make_batch(BLIND, seed=s) for s in range(4)]
    plain = DMPOAgent(SMALL, BLIND, ACTIONS, seed=5)
    reset = DMPOAgent(SMALL.replace(reset_interval=3), BLIND, ACTIONS, seed=5)
    for b in batches[:2]:
        plain.learner.step(b)
        reset.learner.step(b)
    assert tree_equal(plain.learner.state, reset.learner.state)  # nothing differs before the first reset
    key_of_step_3 = jax.random.split(reset.learner.state.key)[0]
    plain.learner.step(batches[2])
    m = reset.learner.step(batches[2])
    s = reset.learner.state
    assert m["network_resets"] == 1 and reset.learner.sgd_steps == 3 and reset.learner.skipped_updates == 0

    fresh = DMPOAgent(SMALL, BLIND, ACTIONS, seed=0).networks.init(jax.random.split(reset_key(key_of_step_3, 3))[1])
    assert tree_equal(s.params, fresh) and tree_equal(s.target_params, fresh)
    assert not tree_equal(s.params, plain.learner.state.params)  # the trained networks are gone
    for name, value in init_duals(SMALL, A).items():
        np.testing.assert_array_equal(np.asarray(s.duals[name]), np.asarray(value))
    moments = _adam_moments(s.opt_state)
    assert moments and all(not np.any(x) for x in moments)  # zero moments, zero counts: a fresh optimiser
    assert tree_equal(s.key, plain.learner.state.key)  # the sampling stream is untouched by the reset

    m = reset.learner.step(batches[3])
    assert m["network_resets"] == 1 and not tree_equal(reset.learner.state.params, fresh)  # it learns again


def test_a_skipped_update_after_a_reset_does_not_reset_again_and_chunks_reset_alike():
    """A non-finite batch does not advance the update count, so the count that triggered a reset must not trigger
    a second one; and ``step_many`` (the scanned chunk) resets at the same step as ``step`` one by one."""
    cfg = SMALL.replace(reset_interval=2)
    assert step_one_by_one_and_chunked(cfg)["network_resets"] == 2

    learner = DMPOAgent(cfg, BLIND, ACTIONS, seed=3).learner
    learner.step(make_batch(BLIND, seed=0))
    learner.step(make_batch(BLIND, seed=1))  # the reset after step 2
    after_reset = learner.state_dict()
    m = learner.step(make_batch(BLIND, seed=9, reward=[np.nan] + [0.0] * 7))
    assert m["update_applied"] == 0 and m["network_resets"] == 1 and learner.sgd_steps == 2
    assert tree_equal(learner.state_dict()["params"], after_reset["params"])
    assert tree_equal(learner.state_dict()["opt_state"], after_reset["opt_state"])


@pytest.mark.parametrize("interval", [-1, 2.5, True])
def test_reset_interval_must_be_a_count_of_steps(interval):
    with pytest.raises(ConfigError, match="reset_interval"):
        SMALL.replace(reset_interval=interval)
