"""The growing action reach (train.action_reach_ramp): a run's actors send, and its replay stores, actions inside
[-reach, reach] until the schedule ends; its learner's action penalty uses the same box; evaluations and a
checkpoint loaded later clip as the actors did then; runners whose actors do not know the run's env steps refuse."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from wildwalk.builders import build_env, load_policy
from wildwalk.config import RunConfig
from wildwalk.errors import ConfigError
from wildwalk.replay import EpisodeStore
from wildwalk.training.action_reach import ReachLimitedPolicy, limit_reach
from wildwalk.training.checkpoint import checkpoint_env_steps
from wildwalk.training.inline import InlineRunner
from wildwalk.training.metrics import read_metrics

REACH, UNTIL = 0.3, 150


def test_bad_stages_are_refused_by_name():
    for bad in (("0.5@100", "0.7@50"), ("0.5",), ("half@100",), ("1.5@100",), ("0@100",), ("-0.5@100",)):
        with pytest.raises(ConfigError, match="action_reach_ramp"):
            RunConfig().replace("train", action_reach_ramp=bad)


class _Wide:
    version = 0

    def act(self, observation, rng, deterministic=False):
        return np.array([-0.9, 0.1, 0.9], np.float32)

    def update(self, version, params):
        self.version = version


def test_the_clip_follows_the_schedule_then_lets_the_whole_range_through():
    steps = {"n": 0}
    policy = ReachLimitedPolicy(_Wide(), ((0.5, 100), (0.75, 200)), lambda: steps["n"])
    seen = []
    for n in (0, 99, 100, 199, 200, 10**6):
        steps["n"] = n
        seen.append(policy.act({}, None))
    expected = [[-0.5, 0.1, 0.5]] * 2 + [[-0.75, 0.1, 0.75]] * 2 + [[-0.9, 0.1, 0.9]] * 2
    np.testing.assert_allclose(np.stack(seen), np.float32(expected))
    assert all(a.dtype == np.float32 for a in seen)
    policy.update(7, None)
    assert policy.version == 7
    inner = _Wide()
    assert limit_reach(inner, (), lambda: 0) is inner  # no schedule: the policy itself


@pytest.fixture(scope="module")
def reach_run(tmp_path_factory):
    run = tmp_path_factory.mktemp("reach") / "run"
    config = RunConfig().replace("train", agent="blind", steps=300, eval_every_steps=100, log_every_s=0.2,
                                 action_reach_ramp=(f"{REACH}@{UNTIL}",), checkpoint_every_steps=100,
                                 keep_checkpoints=0, lockstep=True)
    config = config.replace("task", max_episode_steps=50)
    config = config.replace("replay", min_replay_steps=40, actors_wait=True)
    config = config.replace("dmpo", policy_hidden=(16, 16), critic_hidden=(16, 16), num_atoms=11, num_samples=4)
    InlineRunner(config, run, quiet=True).run()
    return run, config


def _start_steps(episodes):
    """Each episode with the run's env steps when it began (training episodes in the order they were counted)."""
    train = sorted((e for e in episodes if not e.info.get("eval")), key=lambda e: e.info["wall_time_start"])
    out, total = [], 0
    for e in train:
        out.append((total, e))
        total += len(e)
    return out


def test_the_actors_send_and_the_replay_keeps_actions_inside_the_reach_until_the_schedule_ends(reach_run):
    run, _ = reach_run
    episodes = list(EpisodeStore(run / "episodes").load_all())
    early = [e.actions for start, e in _start_steps(episodes) if start < UNTIL]
    late = [e.actions for start, e in _start_steps(episodes) if start >= UNTIL]
    assert early and late
    early, late = np.concatenate(early), np.concatenate(late)
    assert np.abs(early).max() <= REACH + 1e-6
    assert np.isclose(np.abs(early), REACH).mean() > 0.05  # the clip is at work, not just a small policy
    assert np.abs(late).max() > REACH + 0.1  # then the whole range
    evals = [e for e in episodes if e.info.get("eval")]
    assert evals and all(np.abs(e.actions).max() <= 1.0 for e in evals)
    rows = [r for r in read_metrics(run / "metrics.jsonl") if r.get("learner") and "action_reach" in r]
    assert {round(r["action_reach"], 6) for r in rows if r["env_steps"] < UNTIL} <= {REACH}
    assert rows[-1]["action_reach"] == 1.0  # the learner's penalty box grew with the actors'


def test_a_checkpoint_is_loaded_with_the_reach_its_actors_had(reach_run):
    run, config = reach_run
    found = checkpoint_env_steps(run / "checkpoints")
    early = [name for steps, name in found if steps < UNTIL]
    late = [name for steps, name in found if steps >= UNTIL]
    assert early and late
    env = build_env(config, seed=1)
    try:
        obs, _ = env.reset(seed=1)
        for name, reach in ((early[0], REACH), (late[-1], 1.0)):
            policy, counters, _ = load_policy(run, config, env, run / "checkpoints" / name)
            assert policy.reach == pytest.approx(reach)
            actions = np.stack([policy.act(obs, np.random.default_rng(i)) for i in range(20)])
            assert np.abs(actions).max() <= reach + 1e-6
            assert np.abs(actions).max() > REACH + 0.1 or reach < 1  # the late one acts on the whole range
    finally:
        env.close()


def test_the_learners_action_penalty_uses_the_reach():
    """Mutation killed: the reach not handed to the action penalty (the policy loss would not change with it)."""
    from tests.agents.test_dmpo_learner import ACTIONS, BLIND, SMALL, make_batch
    from wildwalk.agents.dmpo import DMPOAgent
    from wildwalk.agents.dmpo.learner import dmpo_losses

    agent = DMPOAgent(SMALL, BLIND, ACTIONS, seed=0)
    state, batch = agent.learner.state, make_batch(BLIND, seed=3)
    key = jax.random.PRNGKey(0)

    def policy_loss(**reach):
        parts, metrics, _ = dmpo_losses(agent.networks, SMALL, state.params, state.duals, state.target_params, batch,
                                        key, **reach)
        return float(parts["policy"]), float(parts["dual"]), float(metrics["action_reach"])

    whole, default, narrow = policy_loss(reach=jnp.float32(1.0)), policy_loss(), policy_loss(reach=jnp.float32(0.2))
    assert whole == default and default[2] == 1.0 and narrow[2] == pytest.approx(0.2)
    assert narrow[1] != whole[1]  # the penalty's temperature dual sees samples outside the narrow box


def test_the_target_critic_scores_samples_outside_the_reach_as_clipped_into_it():
    """A target policy whose samples all lie past the reach (mean 1, std 0.2, reach 0.2): each is executed as 0.2
    on every joint, so all score alike and the E-step has nothing to prefer (its KL ~0); with the whole range the
    same samples differ, and so do their scores. Mutation killed: the critic scoring the raw samples."""
    from tests.agents.test_dmpo_learner import ACTIONS, BLIND, SMALL, make_batch
    from wildwalk.agents.dmpo import DMPOAgent
    from wildwalk.agents.dmpo.learner import dmpo_losses

    agent = DMPOAgent(SMALL, BLIND, ACTIONS, seed=0)
    state, batch = agent.learner.state, make_batch(BLIND, seed=3)
    rng = np.random.default_rng(0)
    target = jax.tree.map(np.asarray, state.target_params)
    target["critic"] = jax.tree.map(lambda x: x + 0.3 * rng.standard_normal(x.shape).astype(x.dtype), target["critic"])
    head = target["policy"]["params"]
    mean_layer, std_layer = sorted(k for k in head if k.startswith("Dense"))[-2:]
    head[mean_layer] = {"kernel": np.zeros_like(head[mean_layer]["kernel"]),
                        "bias": np.full_like(head[mean_layer]["bias"], 1.0)}
    # softplus(b) * (0.5 / softplus(0)) = 0.2
    pre_std = np.log(np.expm1(0.2 * np.log(2.0) / 0.5))
    head[std_layer] = {"kernel": np.zeros_like(head[std_layer]["kernel"]),
                       "bias": np.full_like(head[std_layer]["bias"], pre_std)}

    def kl(reach):
        _, metrics, _ = dmpo_losses(agent.networks, SMALL, state.params, state.duals, target, batch,
                                    jax.random.PRNGKey(1), reach=jnp.float32(reach))
        return float(metrics["kl_nonparametric"])

    assert kl(0.2) < 1e-9 and kl(1.0) > 1e-5
