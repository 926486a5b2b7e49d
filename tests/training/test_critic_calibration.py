"""benchmarks/critic_calibration.py: the returns that followed are computed exactly, and a critic that overvalues
what it sees is caught (a real run's checkpoint, then the same checkpoint with its critic pushed to high returns)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tests.script_loader import load_script


@pytest.fixture(scope="module")
def cc():
    return load_script("benchmarks/critic_calibration.py", "critic_calibration")


def test_returns_to_go_stop_at_a_fall_and_bootstrap_a_cut_off(cc):
    g = cc.returns_to_go(np.array([1.0, 1.0, -20.0]), np.array([1.0, 1.0, 0.0]), 0.5, tail_value=100.0)
    np.testing.assert_allclose(g, [1 + 0.5 * (1 + 0.5 * -20), 1 + 0.5 * -20, -20])  # the tail is never used
    g = cc.returns_to_go(np.array([1.0, 2.0]), np.array([1.0, 1.0]), 0.5, tail_value=8.0)
    np.testing.assert_allclose(g, [1 + 0.5 * (2 + 0.5 * 8), 2 + 0.5 * 8])


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    from tests.training.test_branch import branch_config
    from wildwalk.training.inline import InlineRunner

    run_dir = tmp_path_factory.mktemp("calibration") / "run"
    InlineRunner(branch_config(1200), run_dir, quiet=True).run()
    return run_dir


def test_an_overvaluing_critic_is_caught(cc, run, tmp_path):
    from wildwalk.training.checkpoint import CheckpointDir

    out = tmp_path / "honest"
    assert cc.main(["--run-dir", str(run), "--episodes", "3", "--out", str(out)]) == 0
    honest = json.loads(out.with_suffix(".json").read_text())
    assert honest["episodes"] == 3 and honest["steps"] == 600 and honest["episodes_fell"] == 0  # Pendulum: no falls
    assert np.isfinite(honest["bias_all"]) and out.with_suffix(".png").stat().st_size > 10_000

    # The same checkpoint, its critic's last layer biased towards the top atom: every Q far above what followed.
    ckpts = CheckpointDir(run / "checkpoints", keep=0)
    state, path = ckpts.load_latest()
    critic = state["learner"]["params"]["critic"]["params"]
    head = [layer for layer in critic.values() if "bias" in layer and layer["bias"].shape == (11,)]
    assert len(head) == 1
    head[0]["bias"] = head[0]["bias"] + np.linspace(0, 30, 11, dtype=np.float32)
    ckpts.save(state, int(path.name[5:15]) + 1)
    out = tmp_path / "inflated"
    assert cc.main(["--run-dir", str(run), "--episodes", "3", "--out", str(out)]) == 0
    inflated = json.loads(out.with_suffix(".json").read_text())
    assert inflated["checkpoint"] != honest["checkpoint"] and inflated["q_mean"] > honest["q_mean"] + 50
    # the cut-off tails use the critic too, discounted by their distance: the overvaluation still shows
    assert inflated["bias_all"] > honest["bias_all"] + 50


def test_no_eval_episodes_is_a_clear_error(cc, run, tmp_path):
    with pytest.raises(SystemExit, match="no eval episode"):
        cc.main(["--run-dir", str(run), "--episodes", "3", "--source", "eval", "--out", str(tmp_path / "x")])


def synthetic_run(root, informative: bool, episodes: int = 60, seed: int = 0, checkpoint: str | None = None):
    """Episodes that end in a fall after 20-80 steps with a reward of 1 per step and -20 at the fall; the
    observation holds the steps left (informative) or noise of the same spread (not). With ``checkpoint``: written
    as that checkpoint's eval episodes instead of training episodes."""
    from wildwalk.config import RunConfig
    from wildwalk.replay.store import EpisodeStore
    from wildwalk.types import Episode

    rng = np.random.default_rng(seed)
    root.mkdir(parents=True)
    RunConfig().replace("train", env="gym:Pendulum-v1").replace("dmpo", critic_hidden=(64, 64)).save(
        root / "config.json")
    store = EpisodeStore(root / ("episodes" if checkpoint is None else "eval_episodes"), compress=False)
    info = {"eval": False} if checkpoint is None else {"eval": True, "checkpoint": checkpoint, "context": "nominal"}
    for _ in range(episodes):
        n = int(rng.integers(20, 80))
        left = (n - np.arange(n + 1)).astype(np.float32)
        signal = left / 40.0 if informative else rng.uniform(0, 2, n + 1).astype(np.float32)
        obs = np.stack([signal, rng.normal(size=n + 1).astype(np.float32)], axis=1)
        rewards = np.ones(n, np.float32)
        rewards[-1] = -20.0
        discounts = np.ones(n, np.float32)
        discounts[-1] = 0.0
        store.write(Episode({"proprio": obs}, rng.uniform(-1, 1, (n, 1)).astype(np.float32), rewards, discounts,
                            dict(info)))
    return root


def test_the_probe_tells_a_predictable_fall_from_an_unpredictable_one(cc, tmp_path):
    seen = cc.probe(synthetic_run(tmp_path / "seen", informative=True), 10**9, 60, sgd_steps=3000)
    unseen = cc.probe(synthetic_run(tmp_path / "unseen", informative=False), 10**9, 60, sgd_steps=3000)
    assert seen["episodes"] == unseen["episodes"] == 60
    assert seen["r2_held_out"] > 0.8 and unseen["r2_held_out"] < 0.4
    near, far = seen["by_steps_before_fall"]["10-30"], seen["by_steps_before_fall"]["30-100"]
    assert abs(near["q_mean"] - near["g_mean"]) < 3 and far["q_mean"] > near["q_mean"] + 5
    # a checkpoint's own eval episodes are probed the same way (and only that checkpoint's)
    run = synthetic_run(tmp_path / "eval", informative=True, episodes=30, checkpoint="ckpt-0000000100.msgpack")
    assert cc.probe(run, 0, 60, sgd_steps=3000, checkpoint="ckpt-0000000100.msgpack")["r2_held_out"] > 0.8
    with pytest.raises(SystemExit, match="at least 5 usable episodes"):
        cc.probe(run, 0, 60, sgd_steps=10, checkpoint="ckpt-0000000200.msgpack")
