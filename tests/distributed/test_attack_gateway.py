"""What a robot holding a valid token can send that must not poison or end a run: each attack is refused with a
one-line message naming the field, nothing is stored, and the episodes of others are not lost."""

from __future__ import annotations

import io
import json

import grpc
import numpy as np
import pytest
from distributed_helpers import make_episode, pendulum_spec, tiny_config

from wildwalk.distributed import auth
from wildwalk.distributed.client import GatewayClient, GatewayError
from wildwalk.distributed.robots import RobotRegistry
from wildwalk.distributed.server import GatewayServer, GatewayServicer
from wildwalk.distributed.store_backend import StoreBackend
from wildwalk.distributed.validation import EpisodeSpec, max_episode_steps
from wildwalk.replay import EpisodeStore, encode_episode


def _raw_episode(steps: int = 14, **override) -> bytes:
    """An episode file written without wildwalk's encoder: whatever dtypes an attacker likes."""
    episode = make_episode(steps=steps, episode_id=override.pop("episode_id", "x"))
    arrays = {"obs.proprio": episode.observations["proprio"], "actions": episode.actions,
              "rewards": episode.rewards, "discounts": episode.discounts,
              "info": np.frombuffer(json.dumps(override.pop("info", episode.info)).encode(), np.uint8)}
    arrays.update(override)
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


def _refused(call) -> GatewayError:
    with pytest.raises(GatewayError) as info:
        call()
    assert "\n" not in info.value.message  # one line
    return info.value


@pytest.fixture
def run_gateway(tmp_path, tls_dir, tokens):
    """A gateway whose spec is a real run's: Pendulum's spaces and its 200-step episodes."""
    spec = EpisodeSpec(pendulum_spec().observations, pendulum_spec().action_dim,
                       max_steps=max_episode_steps(tiny_config()))
    backend = StoreBackend(tmp_path / "episodes", spec, compress=False)
    server = GatewayServer(backend, auth.ServerTLS.load(tls_dir), auth.TokenFile(tokens),
                           RobotRegistry(tmp_path / "robots.jsonl"), port=0).start()
    clients = []

    def connect(name: str = "lab-op3") -> GatewayClient:
        client = GatewayClient(server.address, auth.read_token_file(tmp_path / f"{name}.token"),
                               (tls_dir / auth.CA_CERT).read_bytes(), timeout_s=10)
        clients.append(client)
        return client

    yield backend, connect
    for c in clients:
        c.close()
    server.stop(grace=1.0)


@pytest.mark.parametrize("actions, named", [
    (np.full((14, 1), "nan"), "actions has dtype <U3"),  # strings were cast to float32 NaN
    (np.full((14, 1), 1 + 1j, np.complex64), "actions has dtype complex64"),  # complex: imaginary part dropped
    (np.full((14, 1), 1e30, np.float32), "actions must lie in [-1, 1]"),  # huge but finite
    (np.full((14, 1), np.nan, np.float32), "actions holds non-finite values"),
])
def test_finding1_non_finite_or_out_of_range_actions_are_refused(run_gateway, actions, named):
    backend, connect = run_gateway
    err = _refused(lambda: connect().upload(_raw_episode(actions=actions), "x"))
    assert err.code == grpc.StatusCode.INVALID_ARGUMENT and named in err.message
    assert len(backend.store) == 0
    good = encode_episode(make_episode(steps=14, episode_id="good"))
    assert not connect().upload(good, "good").duplicate  # the server keeps serving
    assert len(backend.store) == 1


def test_finding1_huge_rewards_are_refused(run_gateway):
    backend, connect = run_gateway
    err = _refused(lambda: connect().upload(_raw_episode(rewards=np.full(14, 1e30, np.float32)), "x"))
    assert "rewards must lie in" in err.message and len(backend.store) == 0


def test_finding2_an_episode_longer_than_the_env_allows_is_refused(run_gateway):
    backend, connect = run_gateway
    steps = 100_000
    zeros = {"obs.proprio": np.zeros((steps + 1, 3), np.float32), "actions": np.zeros((steps, 1), np.float32),
             "rewards": np.zeros(steps, np.float32), "discounts": np.ones(steps, np.float32)}
    buf = io.BytesIO()
    np.savez_compressed(buf, **zeros, info=np.frombuffer(b'{"episode_id": "long"}', np.uint8))
    assert len(buf.getvalue()) < 1 << 20  # a small upload ...
    err = _refused(lambda: connect().upload(buf.getvalue(), "long"))
    assert err.code == grpc.StatusCode.INVALID_ARGUMENT and "episode length 100,000 steps" in err.message
    assert "limit of 200" in err.message  # ... refused at Pendulum's 200-step limit
    assert len(backend.store) == 0 and backend.env_steps == 0


def test_finding4_a_backend_failure_is_permanent_and_stores_nothing(run_gateway):
    """An episode the learner cannot take (it fails inside insert_episode, before writing) is refused for good,
    not UNKNOWN: the robot sets it aside instead of retrying forever with a new copy per try."""
    backend, connect = run_gateway
    original = backend.insert_episode

    def insert(episode):
        raise ValueError("info.final_info['experiment_time'] must be a number")

    backend.insert_episode = insert
    err = _refused(lambda: connect().upload(encode_episode(make_episode(steps=14, episode_id="a")), "a"))
    assert err.code == grpc.StatusCode.INVALID_ARGUMENT and err.permanent
    assert "experiment_time" in err.message and len(backend.store) == 0
    backend.insert_episode = original


def test_finding4_bad_info_fields_are_refused_before_anything_is_stored(run_gateway):
    backend, connect = run_gateway
    for info, named in [({"episode_id": "b", "final_info": {"experiment_time": "soon"}}, "info.final_info"),
                        ({"episode_id": "b", "step_info_mean": "x"}, "info.step_info_mean"),
                        ({"episode_id": "b", "location": "L" * 10_000}, "info.location"),
                        ({"episode_id": "b", "policy_version": 1.5}, "info.policy_version")]:
        err = _refused(lambda: connect().upload(_raw_episode(info=info, episode_id="b"), "b"))
        assert err.permanent and named in err.message, err.message
    assert len(backend.store) == 0


def test_finding9_heartbeat_text_is_bounded(run_gateway, tmp_path):
    backend, connect = run_gateway
    client = connect()
    client.heartbeat(location="lab")
    before = (tmp_path / "robots.jsonl").stat().st_size
    err = _refused(lambda: client.heartbeat(location="L" * (3 << 20)))
    assert err.code == grpc.StatusCode.INVALID_ARGUMENT and "'location'" in err.message
    err = _refused(lambda: client.heartbeat(state="S" * 1000))
    assert "'state'" in err.message
    assert (tmp_path / "robots.jsonl").stat().st_size == before


def test_finding9_a_robot_cannot_mark_its_episode_as_evaluation(run_gateway):
    backend, connect = run_gateway
    episode = make_episode(steps=14, episode_id="e")
    episode.info["eval"] = True
    connect().upload(encode_episode(episode), "e")
    [stored] = EpisodeStore(backend.store.directory).load_all()
    assert not stored.info.get("eval", False) and stored.info["claimed_eval"] is True


def test_finding9_duplicates_are_keyed_by_robot_and_id(run_gateway):
    """Two robots may pick the same id: each one's episode is stored; a retry by the same robot is not."""
    backend, connect = run_gateway
    lab, home = connect("lab-op3"), connect("home-op3")
    assert not lab.upload(encode_episode(make_episode(steps=14, seed=1, episode_id="ep-0")), "ep-0").duplicate
    assert not home.upload(encode_episode(make_episode(steps=14, seed=2, episode_id="ep-0")), "ep-0").duplicate
    assert lab.upload(encode_episode(make_episode(steps=14, seed=1, episode_id="ep-0")), "ep-0").duplicate
    robots = sorted(e.info["robot"] for e in EpisodeStore(backend.store.directory).load_all())
    assert robots == ["home-op3", "lab-op3"]


def test_finding9_max_episode_size_must_be_finite():
    with pytest.raises(ValueError, match="max_episode_bytes"):
        GatewayServicer(None, None, None, max_episode_bytes=float("nan"))
    from wildwalk.cli import main

    with pytest.raises(SystemExit) as info:
        main(["serve", "--run-dir", "/nonexistent", "--max-episode-mb", "nan"])
    assert info.value.code == 2
