"""Two simulated robots in different locations train one learner through the gateway (real gRPC + TLS on
loopback, real files): the learner's episodes on disk are exactly the episodes the robots finished."""

from __future__ import annotations

import threading

import jax
import numpy as np

from distributed_helpers import finished_ids, stored_ids, tiny_config

from wildwalk.distributed import auth
from wildwalk.distributed.client import GatewayClient
from wildwalk.distributed.learner_host import GatewayLearner
from wildwalk.distributed.robot_link import run_robot
from wildwalk.training.metrics import read_metrics


def test_two_robots_in_two_places_train_one_learner(tmp_path, tls_dir, tokens):
    run_dir = tmp_path / "run"
    learner = GatewayLearner(tiny_config(), run_dir, auth.ServerTLS.load(tls_dir), tokens, port=0)
    server = threading.Thread(target=learner.run, name="learner")
    server.start()
    ca = (tls_dir / auth.CA_CERT).read_bytes()
    links, robots = {}, []
    try:
        for name, location in (("lab-op3", "lab"), ("home-op3", "home")):
            client = GatewayClient(learner.address, auth.read_token_file(tmp_path / f"{name}.token"), ca)

            def go(client=client, name=name, location=location):
                links[name] = run_robot(client, tmp_path / f"spool-{name}", location=location, seed=len(links),
                                        name=name, max_episodes=4, first_weights_timeout_s=60, heartbeat_s=0.5)

            robots.append(threading.Thread(target=go, name=name))
            robots[-1].start()
        for r in robots:
            r.join(timeout=240)
        assert not any(r.is_alive() for r in robots)
        # What a robot would be sent now: weights the learner has updated from these episodes (version = applied
        # SGD steps; the robots' own fetches may have timed out on a busy machine, so ask with a long deadline).
        probe = GatewayClient(learner.address, auth.read_token_file(tmp_path / "lab-op3.token"), ca)
        served = probe.fetch_weights(-1, timeout=120)
        probe.close()
    finally:
        learner.shutdown()
        server.join(timeout=60)

    reported = finished_ids(tmp_path / "spool-lab-op3") + finished_ids(tmp_path / "spool-home-op3")
    on_disk = stored_ids(run_dir / "episodes")
    assert len(reported) == 8
    assert sorted(on_disk) == sorted(reported)  # none lost, none twice
    assert all(len(links[n].spool) == 0 for n in links)
    rows = [r for r in read_metrics(run_dir / "metrics.jsonl") if r.get("eval") is False]
    assert {r["actor"] for r in rows} == {"lab-op3", "home-op3"}
    assert {r["location"] for r in rows} == {"lab", "home"}
    # It learned from them, and serves what it learned: the weights on offer are a trained version, finite, and
    # no robot ever acted on a version the learner had not reached.
    learner_rows = [r for r in read_metrics(run_dir / "metrics.jsonl") if r.get("learner")]
    assert served is not None
    version, weights = served
    assert 0 < version <= learner_rows[-1]["sgd_steps"]
    assert all(np.all(np.isfinite(np.asarray(w))) for w in jax.tree.leaves(weights))
    assert max(r["policy_version"] for r in rows) <= version
    for name in links:  # each robot's policy only moves forward
        own = [r["policy_version"] for r in rows if r["actor"] == name]
        assert own == sorted(own), own
    events = (run_dir / "robots.jsonl").read_text()
    assert '"robot": "lab-op3"' in events and '"robot": "home-op3"' in events


def test_a_gateway_robot_acts_inside_the_growing_action_reach_at_the_learners_count(tmp_path, tls_dir, tokens):
    """train.action_reach_ramp's clock is the learner's env steps: a remote robot learns it from the learner's
    replies and acts inside the reach until then (the narrowest reach before the learner has answered), and with
    the whole range once the learner has passed the schedule."""
    from wildwalk.replay import EpisodeStore

    reach, until = 0.3, 600
    run_dir = tmp_path / "run"
    config = tiny_config(action_reach_ramp=(f"{reach}@{until}",))
    learner = GatewayLearner(config, run_dir, auth.ServerTLS.load(tls_dir), tokens, port=0)
    server = threading.Thread(target=learner.run, name="learner")
    server.start()
    ca = (tls_dir / auth.CA_CERT).read_bytes()
    try:
        client = GatewayClient(learner.address, auth.read_token_file(tmp_path / "lab-op3.token"), ca)
        link = run_robot(client, tmp_path / "spool", location="lab", seed=0, name="lab-op3", max_episodes=8,
                         first_weights_timeout_s=60, heartbeat_s=0.2)
    finally:
        learner.shutdown()
        server.join(timeout=60)

    episodes = sorted(EpisodeStore(run_dir / "episodes").load_all(), key=lambda e: e.info["wall_time_start"])
    assert len(episodes) == 8
    starts = np.cumsum([0] + [len(e) for e in episodes[:-1]])  # the learner's count as each episode began
    early = np.concatenate([e.actions for s, e in zip(starts, episodes) if s < until])
    assert np.abs(early).max() <= reach + 1e-6
    assert np.isclose(np.abs(early), reach).mean() > 0.05  # the clip is at work, not just a small policy
    assert np.abs(episodes[-1].actions).max() > reach + 0.1  # the robot heard the learner pass the schedule
    assert link.learner_env_steps >= until
