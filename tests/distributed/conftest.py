"""Shared fixtures: real TLS material (made with ``cryptography``), real token files, a real gRPC gateway on a free
loopback port."""

from __future__ import annotations

import logging

import numpy as np
import pytest
from distributed_helpers import pendulum_spec

from wildwalk.distributed import auth
from wildwalk.distributed.client import GatewayClient
from wildwalk.distributed.robots import RobotRegistry
from wildwalk.distributed.server import GatewayServer
from wildwalk.distributed.store_backend import StoreBackend


@pytest.fixture(scope="session")
def tls_dir(tmp_path_factory):
    directory = tmp_path_factory.mktemp("tls")
    auth.init_tls(directory)
    return directory


@pytest.fixture
def tokens(tmp_path):
    path = tmp_path / "tokens.txt"
    for name in ("lab-op3", "home-op3"):
        auth.add_robot(path, name, tmp_path / f"{name}.token")
    return path


@pytest.fixture
def gateway(tmp_path, tls_dir, tokens):
    backend = StoreBackend(tmp_path / "episodes", pendulum_spec(), weights=(3, {"w": np.arange(4.0)}),
                           config_json='{"hello": 1}', compress=False)
    server = GatewayServer(backend, auth.ServerTLS.load(tls_dir), auth.TokenFile(tokens),
                           RobotRegistry(tmp_path / "robots.jsonl", timeout_s=1.0), port=0,
                           max_episode_bytes=4 << 20).start()
    yield server, backend
    server.stop(grace=1.0)


@pytest.fixture
def connect(gateway, tls_dir, tmp_path):
    clients = []

    def make(name: str = "lab-op3", token: str | None = None) -> GatewayClient:
        token = token if token is not None else auth.read_token_file(tmp_path / f"{name}.token")
        client = GatewayClient(gateway[0].address, token, (tls_dir / auth.CA_CERT).read_bytes(), timeout_s=10)
        clients.append(client)
        return client

    yield make
    for c in clients:
        c.close()


@pytest.fixture(autouse=True)
def _log_level(caplog):
    caplog.set_level(logging.INFO)
