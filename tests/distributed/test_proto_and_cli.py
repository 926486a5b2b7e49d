"""The committed protobuf modules match gateway.proto; the serve/actor command-line helpers for TLS and tokens;
the token file is re-read on change (revocation without restart)."""

from __future__ import annotations

import pytest

from wildwalk.cli import main
from wildwalk.distributed import auth
from wildwalk.distributed.gateway import compile as gateway_compile
from wildwalk.errors import WildwalkError


def test_committed_generated_code_matches_the_proto(tmp_path):
    generated = gateway_compile.compile_proto(tmp_path)
    for path in generated:
        committed = gateway_compile.HERE / path.name
        assert committed.read_text() == path.read_text(), (
            f"{committed} is stale: run python -m wildwalk.distributed.gateway.compile")


def test_init_tls_add_and_revoke_robot(tmp_path, capsys):
    from cryptography import x509

    assert main(["serve", "--init-tls", str(tmp_path / "tls"), "--tls-host", "learner.example",
                 "--tls-host", "127.0.0.1"]) == 0
    cert = x509.load_pem_x509_certificate((tmp_path / "tls" / auth.SERVER_CERT).read_bytes())
    sans = cert.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    assert sans.get_values_for_type(x509.DNSName) == ["learner.example"]
    assert (tmp_path / "tls" / auth.SERVER_KEY).stat().st_mode & 0o077 == 0  # private key not readable by others
    ca_before = (tmp_path / "tls" / auth.CA_CERT).read_bytes()
    auth.init_tls(tmp_path / "tls")  # a new server certificate keeps the CA robots already trust
    assert (tmp_path / "tls" / auth.CA_CERT).read_bytes() == ca_before

    run = tmp_path / "run"
    assert main(["serve", "--run-dir", str(run), "--add-robot", "lab-op3"]) == 0
    token = auth.read_token_file(run / "robots" / "lab-op3.token")
    tokens = auth.TokenFile(run / "tokens.txt")
    assert tokens.robot_for(token) == "lab-op3" and tokens.robot_for(token + "x") is None
    assert main(["serve", "--run-dir", str(run), "--add-robot", "home-op3"]) == 0
    assert main(["serve", "--run-dir", str(run), "--revoke-robot", "lab-op3"]) == 0
    assert tokens.robot_for(token) is None  # the same TokenFile object: re-read because the file changed
    assert tokens.names() == ["home-op3"]
    assert main(["serve", "--run-dir", str(run), "--revoke-robot", "lab-op3"]) == 1
    assert "had no token" in capsys.readouterr().out


def test_token_file_errors_are_clear(tmp_path):
    with pytest.raises(WildwalkError, match="does not exist"):
        auth.TokenFile(tmp_path / "missing.txt")
    bad = tmp_path / "tokens.txt"
    bad.write_text("only-one-field\n")
    with pytest.raises(WildwalkError, match="tokens.txt:1"):
        auth.TokenFile(bad)
    with pytest.raises(WildwalkError, match="bad name"):
        auth.add_robot(bad, "bad name")
    empty = tmp_path / "robot.token"
    empty.write_text("\n")
    with pytest.raises(WildwalkError, match="empty"):
        auth.read_token_file(empty)


def test_actor_refuses_ros_without_a_driver_and_missing_ca(tmp_path, capsys):
    from wildwalk.config import RunConfig
    from wildwalk.builders import build_env

    try:
        import wildwalk.robot.ros_op3  # noqa: F401
    except ImportError:
        with pytest.raises(WildwalkError, match="ROS OP3 driver"):
            build_env(RunConfig(), seed=0, location="lab", robot="ros")
    with pytest.raises(WildwalkError, match="drives the OP3"):
        build_env(RunConfig().replace("train", env="gym:Pendulum-v1"), seed=0, robot="ros")
    token = tmp_path / "r.token"
    token.write_text("abc\n")
    code = main(["actor", "--server", "127.0.0.1:1", "--token-file", str(token), "--ca-cert",
                 str(tmp_path / "nope.pem")])
    assert code == 2 and "--ca-cert" in capsys.readouterr().err


def test_train_picks_ray_only_when_asked():
    """The runner is explicit: several actors stay actor threads unless --runner ray says otherwise, and a Ray
    setting without --runner ray is refused with the flag named, not silently taken as a switch to Ray."""
    import argparse

    from wildwalk.commands.train import add_runner_arguments, wants_ray
    from wildwalk.config import RunConfig
    from wildwalk.errors import WildwalkError

    parser = argparse.ArgumentParser()
    add_runner_arguments(parser)
    one, two = RunConfig(), RunConfig().replace("train", actors=2)
    assert not wants_ray(parser.parse_args([]), one)  # the default stays one process, no outside services
    assert not wants_ray(parser.parse_args([]), two)
    assert wants_ray(parser.parse_args(["--runner", "ray"]), two)
    assert wants_ray(parser.parse_args(["--runner", "ray", "--locations", "lab,home"]), two)
    for flags, name in ((["--locations", "lab,home"], "--locations"), (["--ray-address", "127.0.0.1:6379"],
                                                                       "--ray-address")):
        with pytest.raises(WildwalkError, match=f"{name} is a Ray runner setting: add --runner ray"):
            wants_ray(parser.parse_args(flags), one)
