"""The Ray cluster a run starts for itself: a neighbour on the network or on the machine without the token can
neither reach it nor run code in it; joining someone else's cluster requires token authentication."""

from __future__ import annotations

import os
import subprocess
import sys

import psutil
import pytest

from wildwalk.distributed import ray_runner
from wildwalk.errors import WildwalkError

_NO_TOKEN_DRIVER = """
import os, ray
ray.init(address={address!r}, logging_level="ERROR")
@ray.remote
def whoami():
    return os.getuid()
print("RAN AS", ray.get(whoami.remote(), timeout=20))
"""


def _listening(process: psutil.Process) -> list[tuple[str, int, str]]:
    found = []
    for child in [process, *process.children(recursive=True)]:
        try:
            for conn in child.net_connections(kind="inet"):
                if conn.status == psutil.CONN_LISTEN:
                    found.append((conn.laddr.ip, conn.laddr.port, child.name()))
        except psutil.Error:
            continue  # a worker that exited meanwhile
    return found


def test_local_cluster_is_loopback_only_and_refuses_a_driver_without_the_token():
    import ray

    assert not ray.is_initialized()
    ray_runner.init_ray(None, quiet=True)
    try:
        @ray.remote
        def pid():
            return os.getpid()

        assert ray.get(pid.remote()) > 0  # the run's own driver (it holds the token) works
        address = ray.get_runtime_context().gcs_address
        assert address.startswith("127.0.0.1:")
        listeners = _listening(psutil.Process())
        assert listeners, "expected Ray's servers among this process's children"
        exposed = [(ip, port, name) for ip, port, name in listeners
                   if ip not in ("127.0.0.1", "::1", "::ffff:127.0.0.1")]
        assert not exposed, f"Ray ports on non-loopback interfaces: {exposed}"

        # a second driver on the same machine, with no token: refused, nothing ran
        env = {k: v for k, v in os.environ.items() if not k.startswith("RAY_")}
        result = subprocess.run([sys.executable, "-c", _NO_TOKEN_DRIVER.format(address=address)], env=env,
                                capture_output=True, text=True, timeout=90)
        assert result.returncode != 0 and "RAN AS" not in result.stdout
        assert "AuthenticationError" in result.stderr or "token" in result.stderr.lower()
    finally:
        ray.shutdown()


def test_joining_a_cluster_requires_token_auth(monkeypatch, tmp_path):
    monkeypatch.setenv("HOME", str(tmp_path))  # no ~/.ray/auth_token
    for name in ("RAY_AUTH_MODE", "RAY_AUTH_TOKEN", "RAY_AUTH_TOKEN_PATH"):
        monkeypatch.delenv(name, raising=False)
    with pytest.raises(WildwalkError, match="RAY_AUTH_MODE=token"):
        ray_runner.check_cluster_auth("10.0.0.5:6379")
    monkeypatch.setenv("RAY_AUTH_MODE", "token")
    with pytest.raises(WildwalkError, match="no Ray token"):
        ray_runner.check_cluster_auth("10.0.0.5:6379")
    token = tmp_path / "token"
    token.write_text("secret\n")
    monkeypatch.setenv("RAY_AUTH_TOKEN_PATH", str(token))
    ray_runner.check_cluster_auth("10.0.0.5:6379")  # accepted


def test_public_node_addresses_are_reported(caplog):
    nodes = [{"NodeManagerAddress": "10.1.2.3"}, {"NodeManagerAddress": "127.0.0.1"},
             {"NodeManagerAddress": "8.8.8.8"}]
    assert ray_runner.warn_public_nodes(nodes) == ["8.8.8.8"]
    assert "8.8.8.8" in caplog.text
