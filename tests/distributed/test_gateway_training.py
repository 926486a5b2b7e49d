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
