"""How fast episodes go through the gateway into durable replay: episodes/s and MB/s, for ``wildwalk bench``.

What is measured is the whole acknowledged path a robot's upload takes — TLS, token check, chunking, SHA-256,
decoding, the run's shape and finiteness checks, and the learner's durable write (encode, fsync, rename, fsync of
the directory) — into a real :class:`~wildwalk.replay.EpisodeStore` on ``directory``'s disk, from ``robots``
concurrent clients over loopback. No learner competes for the CPU, so this is the gateway's ceiling; MB/s counts
the encoded bytes sent (what crosses the network).
"""

from __future__ import annotations

import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from wildwalk.replay import encode_episode
from wildwalk.types import Episode


def synthetic_episode(steps: int, vision: bool, seed: int, episode_id: str) -> Episode:
    """An OP3-court-shaped episode: proprio history (and two 64x64 RGB frames per step for vision)."""
    from wildwalk.task.history import proprio_size  # the OP3 court's real observation sizes

    rng = np.random.default_rng(seed)
    obs = {"proprio": rng.standard_normal((steps + 1, proprio_size(5))).astype(np.float32)}
    if vision:
        # smooth-ish images compress like camera frames do, unlike uniform noise
        base = rng.integers(0, 255, (1, 2, 64, 64, 3), dtype=np.uint8)
        obs["pixels"] = (base + rng.integers(0, 8, (steps + 1, 1, 1, 1, 1), dtype=np.uint8)).astype(np.uint8)
    return Episode(observations=obs, actions=rng.uniform(-1, 1, (steps, 20)).astype(np.float32),
                   rewards=rng.standard_normal(steps).astype(np.float32), discounts=np.ones(steps, np.float32),
                   info={"episode_id": episode_id})


def gateway_throughput(episodes: int = 40, steps: int = 200, vision: bool = True, robots: int = 2,
                       directory: str | Path | None = None, compress: bool = True) -> dict[str, Any]:
    """Upload ``episodes`` episodes of ``steps`` steps from ``robots`` clients; returns the rates."""
    from wildwalk.distributed import auth
    from wildwalk.distributed.client import GatewayClient
    from wildwalk.distributed.robots import RobotRegistry
    from wildwalk.distributed.server import GatewayServer
    from wildwalk.distributed.store_backend import StoreBackend
    from wildwalk.distributed.validation import EpisodeSpec

    with tempfile.TemporaryDirectory(prefix="wildwalk-bench-", dir=directory) as tmp:
        tmp = Path(tmp)
        auth.init_tls(tmp / "tls")
        for r in range(robots):
            auth.add_robot(tmp / "tokens.txt", f"bench-{r}", tmp / f"bench-{r}.token")
        sample = synthetic_episode(steps, vision, 0, "x")
        spec = EpisodeSpec({k: (v.shape[1:], v.dtype.name) for k, v in sample.observations.items()},
                           sample.actions.shape[1])
        backend = StoreBackend(tmp / "episodes", spec, compress=compress)
        server = GatewayServer(backend, auth.ServerTLS.load(tmp / "tls"), auth.TokenFile(tmp / "tokens.txt"),
                               RobotRegistry(None), port=0).start()
        ca = (tmp / "tls" / auth.CA_CERT).read_bytes()
        payloads = [encode_episode(synthetic_episode(steps, vision, i, f"bench-{i}"), compress=compress)
                    for i in range(episodes)]
        clients = [GatewayClient(server.address, auth.read_token_file(tmp / f"bench-{r}.token"), ca)
                   for r in range(robots)]
        clients[0].heartbeat()  # connect (TLS handshake) before the clock starts
        errors: list[BaseException] = []

        def send(r: int) -> None:
            try:
                for i in range(r, episodes, robots):
                    clients[r].upload(payloads[i], f"bench-{i}")
            except BaseException as exc:  # noqa: BLE001
                errors.append(exc)

        threads = [threading.Thread(target=send, args=(r,)) for r in range(robots)]
        start = time.perf_counter()
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        elapsed = time.perf_counter() - start
        for c in clients:
            c.close()
        server.stop(grace=1.0)
        if errors:
            raise errors[0]
        stored = len(backend.store)
        sent = sum(len(p) for p in payloads)
    return {"gateway_episodes": episodes, "gateway_stored": stored, "gateway_steps_per_episode": steps,
            "gateway_vision": vision, "gateway_robots": robots, "gateway_seconds": elapsed,
            "gateway_episodes_per_s": episodes / elapsed, "gateway_mb_per_s": sent / elapsed / 1e6,
            "gateway_mb_per_episode": sent / episodes / 1e6, "gateway_env_steps_per_s": episodes * steps / elapsed}


def run_all(quick: bool = False) -> dict[str, Any]:
    """``wildwalk bench``'s gateway section: OP3-court-shaped vision and blind episodes from two robots."""
    n_vision, n_blind = (6, 20) if quick else (30, 100)
    vision = gateway_throughput(episodes=n_vision, steps=200, vision=True, robots=2)
    blind = gateway_throughput(episodes=n_blind, steps=200, vision=False, robots=2)
    return {f"{key}_{kind}": value for kind, result in (("vision", vision), ("blind", blind))
            for key, value in result.items() if key != "gateway_vision"}


if __name__ == "__main__":
    import json

    print(json.dumps(gateway_throughput(), indent=2))
