"""The gateway over real gRPC + TLS on loopback: durable, idempotent uploads; weights only when newer; heartbeats;
and every kind of bad call refused with a clear error while the server keeps serving the others."""

from __future__ import annotations

import json
import threading

import grpc
import numpy as np
import pytest

from wildwalk.distributed import auth, codec
from wildwalk.distributed.client import GatewayError
from wildwalk.distributed.gateway import gateway_pb2 as pb
from wildwalk.replay import EpisodeStore, encode_episode

from distributed_helpers import make_episode


def test_upload_is_durable_and_idempotent(gateway, connect):
    server, backend = gateway
    client = connect()
    data = encode_episode(make_episode(seed=1, episode_id="r1-0"))
    reply = client.upload(data, "r1-0")
    assert not reply.duplicate and reply.env_steps == 20
    # acknowledged => on disk, as the robot sent it, with the sender's name from its token
    stored = list(EpisodeStore(backend.store.directory).load_all())
    assert [e.info["episode_id"] for e in stored] == ["r1-0"] and stored[0].info["actor"] == "lab-op3"
    np.testing.assert_array_equal(stored[0].actions, make_episode(seed=1).actions)
    # a retry (lost acknowledgement) and racing retries store nothing new
    assert client.upload(data, "r1-0").duplicate
    data2 = encode_episode(make_episode(seed=2, episode_id="r1-1"))
    replies = []
    threads = [threading.Thread(target=lambda: replies.append(client.upload(data2, "r1-1"))) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert sorted(r.duplicate for r in replies) == [False, True, True, True]
    assert len(backend.store) == 2


def test_large_episode_is_chunked(gateway, connect):
    server, backend = gateway
    data = encode_episode(make_episode(steps=60_000, seed=3, episode_id="big"), compress=False)
    assert len(list(codec.chunks(data))) >= 2  # > 1 MiB: more than one gRPC message
    assert not connect().upload(data, "big").duplicate
    [stored] = list(backend.store.load_all())
    np.testing.assert_array_equal(stored.rewards, make_episode(steps=60_000, seed=3).rewards)


def test_weights_only_when_newer_and_heartbeat(gateway, connect, tmp_path):
    server, _ = gateway
    client = connect()
    version, params = client.fetch_weights(-1)
    assert version == 3 and np.array_equal(params["w"], np.arange(4.0))
    assert client.fetch_weights(3) is None
    reply = client.heartbeat(location="lab", uptime_s=1.5, episodes_finished=2, policy_version=3)
    assert reply.latest_version == 3  # the newest version handed out
    assert json.loads(client.run_config()) == {"hello": 1}
    [status] = server.registry.snapshot()
    assert status.robot == "lab-op3" and status.up and status.location == "lab"
    rows = [json.loads(line) for line in (tmp_path / "robots.jsonl").read_text().splitlines()]
    assert [r["event"] for r in rows] == ["up", "heartbeat"] and rows[0]["robot"] == "lab-op3"


def _refused(call) -> GatewayError:
    with pytest.raises(GatewayError) as info:
        call()
    return info.value


def test_bad_calls_are_refused_clearly_and_the_server_keeps_serving(gateway, connect, tokens, caplog):
    server, backend = gateway
    good = connect("home-op3")
    data = encode_episode(make_episode(seed=5, episode_id="ok"))

    err = _refused(lambda: connect(token="not-a-token").upload(data, "x"))
    assert err.code == grpc.StatusCode.UNAUTHENTICATED and "not accepted" in err.message
    err = _refused(lambda: connect(token="").heartbeat())
    assert err.code == grpc.StatusCode.UNAUTHENTICATED

    # revoked while the server runs: refused from the next call on, others unaffected
    lab = connect("lab-op3")
    lab.heartbeat()
    assert auth.revoke_robot(tokens, "lab-op3")
    err = _refused(lambda: lab.upload(data, "ok"))
    assert err.code == grpc.StatusCode.UNAUTHENTICATED and "revoked" in err.message

    # garbled: bytes that are not an episode, and an episode whose bytes were damaged in transit
    err = _refused(lambda: good.upload(b"\x00garbage" * 100, "g1"))
    assert err.code == grpc.StatusCode.INVALID_ARGUMENT and "garbled" in err.message
    damaged = bytearray(data)
    damaged[len(damaged) // 2] ^= 0xFF
    digest = codec.sha256(data)  # the checksum of what was meant
    stub_call = good._stub.UploadEpisode
    with pytest.raises(grpc.RpcError) as info:
        stub_call(iter([pb.EpisodeChunk(episode_id="g2", total_bytes=len(data), sha256=digest,
                                        data=bytes(damaged))]), timeout=10)
    assert info.value.code() == grpc.StatusCode.INVALID_ARGUMENT and "SHA-256" in info.value.details()

    # oversized (the fixture's limit is 4 MiB)
    big = encode_episode(make_episode(steps=250_000, seed=6, episode_id="big"), compress=False)
    err = _refused(lambda: good.upload(big, "big"))
    assert err.code == grpc.StatusCode.RESOURCE_EXHAUSTED and "limit" in err.message

    # wrong shapes for this run, and non-finite values
    wrong = encode_episode(make_episode(seed=7, episode_id="w", obs_dim=5))
    err = _refused(lambda: good.upload(wrong, "w"))
    assert err.code == grpc.StatusCode.INVALID_ARGUMENT and "shape" in err.message
    nan = make_episode(seed=8, episode_id="n")
    nan.rewards[3] = np.nan
    err = _refused(lambda: good.upload(encode_episode(nan), "n"))
    assert err.code == grpc.StatusCode.INVALID_ARGUMENT and "non-finite" in err.message
    # ... unless the robot flagged it invalid (a sensor fault): then it is kept, never trained on
    nan.info["invalid"] = True
    assert not good.upload(encode_episode(nan), "n").duplicate

    # every refusal logged, with the robot's name where known; nothing bad stored; good uploads still work
    assert "refused" in caplog.text and "home-op3" in caplog.text
    assert not good.upload(data, "ok").duplicate
    ids = sorted(e.info["episode_id"] for e in backend.store.load_all())
    assert ids == ["n", "ok"]
    assert server.servicer.refusals["UNAUTHENTICATED"] >= 3


def test_bench_measures_vision_episodes_into_durable_replay(tmp_path):
    from wildwalk.distributed.bench import gateway_throughput

    result = gateway_throughput(episodes=4, steps=20, vision=True, robots=2, directory=tmp_path)
    assert result["gateway_stored"] == 4  # every episode timed was acknowledged and on disk
    assert result["gateway_episodes_per_s"] > 0 and result["gateway_mb_per_s"] > 0


def test_uploader_drains_oldest_first_sets_refused_aside_and_backs_off(gateway, connect, tmp_path, tls_dir):
    from wildwalk.distributed.client import Backoff, GatewayClient, Spool, Uploader

    server, backend = gateway
    spool = Spool(tmp_path / "spool", compress=False)
    bad = make_episode(seed=1, episode_id="r-0")
    bad.rewards[0] = np.inf  # not flagged invalid: the learner refuses it for good
    for episode in (bad, make_episode(seed=2, episode_id="r-1"), make_episode(seed=3, episode_id="r-2")):
        spool.put(episode)
    uploader = Uploader(connect(), spool)
    while uploader.step():
        pass
    assert uploader.uploaded == ["r-1", "r-2"] and [i for i, _ in uploader.rejected] == ["r-0"]
    assert not spool.pending() and len(list(spool.rejected_dir.glob("ep-*.npz"))) == 1  # kept, not deleted
    assert "non-finite" in next(spool.rejected_dir.glob("*.reason.txt")).read_text()
    assert spool.finished_ids() == {"r-0", "r-1", "r-2"} and spool.finished_ids(include_rejected=False) == {"r-1", "r-2"}

    # the learner away: the attempt fails fast, the spool keeps the episode, and the next try is backed off
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        dead = f"127.0.0.1:{s.getsockname()[1]}"
    away = GatewayClient(dead, "t", (tls_dir / auth.CA_CERT).read_bytes(), timeout_s=2)
    spool.put(make_episode(seed=4, episode_id="r-3"))
    backoff = Backoff(base_s=0.5, cap_s=1.0, seed=0)
    uploader = Uploader(away, spool, backoff)
    assert not uploader.step() and uploader.last_error is not None and not uploader.last_error.permanent
    assert backoff.failures == 1 and len(spool.pending()) == 1
    away.close()
