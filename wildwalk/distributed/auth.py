"""Who may talk to the learner: TLS material for the gateway and one bearer token per robot.

TLS (``init_tls``): a self-signed CA and a server certificate it signs, made with ``cryptography``. The robot gets
``ca.pem`` only and so trusts exactly this learner; the server keeps ``server.key`` (mode 0600). The CA's private
key is kept beside them (0600) so that ``--init-tls`` can later issue a new server certificate without every
robot having to get a new ``ca.pem``.

Tokens (``TokenFile``): the learner keeps a text file with one ``<robot name> <token>`` line per robot; each robot
keeps its own token in a file of its own. Why a file, re-read whenever it changes: revoking a robot is deleting
its line (``revoke_robot`` or an editor), and takes effect on that robot's next call without restarting the
learner — a restart would stop learning for every other robot. Why a change check per call (one ``stat``) rather
than a timer: revocation is then immediate and there is no thread to manage. Tokens are compared with
``hmac.compare_digest`` so a wrong token's timing says nothing about the right one.
"""

from __future__ import annotations

import dataclasses
import datetime
import hmac
import ipaddress
import os
import re
import secrets
import threading
from pathlib import Path

from wildwalk.errors import WildwalkError
from wildwalk.replay.durable import PRIVATE_MODE, atomic_write

CA_CERT, CA_KEY = "ca.pem", "ca.key"
SERVER_CERT, SERVER_KEY = "server.pem", "server.key"
DEFAULT_HOSTS = ("localhost", "127.0.0.1", "::1")
_NAME = re.compile(r"^[A-Za-z0-9_.-]{1,64}$")


# ---------------------------------------------------------------------------------------------------- TLS
def _write_private(path: Path, data: bytes) -> None:
    """Owner-only (0600), atomic, through a fresh temp name: a file or symlink left at a guessable temp name can
    neither keep the secret readable by others nor redirect it."""
    atomic_write(path, data, mode=PRIVATE_MODE)


def init_tls(directory: str | os.PathLike, hosts: tuple[str, ...] | list[str] = DEFAULT_HOSTS,
             days: int = 3650) -> dict[str, Path]:
    """Create (or reuse) a CA in ``directory`` and issue a server certificate for ``hosts`` (DNS names or IPs).

    Returns the paths of ``ca``, ``cert`` and ``key``. An existing CA is kept, so robots' ``ca.pem`` stays valid.
    """
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    now = datetime.datetime.now(datetime.timezone.utc)
    valid_from, valid_to = now - datetime.timedelta(minutes=5), now + datetime.timedelta(days=days)
    pem = serialization.Encoding.PEM
    key_format = (serialization.PrivateFormat.PKCS8, serialization.NoEncryption())

    if (directory / CA_CERT).exists() and (directory / CA_KEY).exists():
        ca_cert = x509.load_pem_x509_certificate((directory / CA_CERT).read_bytes())
        ca_key = serialization.load_pem_private_key((directory / CA_KEY).read_bytes(), password=None)
    else:
        ca_key = ec.generate_private_key(ec.SECP256R1())
        ca_name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, "wildwalk learner CA")])
        ca_cert = (
            x509.CertificateBuilder().subject_name(ca_name).issuer_name(ca_name).public_key(ca_key.public_key())
            .serial_number(x509.random_serial_number()).not_valid_before(valid_from).not_valid_after(valid_to)
            .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
            .add_extension(x509.KeyUsage(digital_signature=True, key_cert_sign=True, crl_sign=True,
                                         content_commitment=False, key_encipherment=False, data_encipherment=False,
                                         key_agreement=False, encipher_only=False, decipher_only=False), critical=True)
            .sign(ca_key, hashes.SHA256())
        )
        _write_private(directory / CA_KEY, ca_key.private_bytes(pem, *key_format))
        (directory / CA_CERT).write_bytes(ca_cert.public_bytes(pem))

    names: list[x509.GeneralName] = []
    for host in hosts:
        try:
            names.append(x509.IPAddress(ipaddress.ip_address(host)))
        except ValueError:
            names.append(x509.DNSName(host))
    key = ec.generate_private_key(ec.SECP256R1())
    cert = (
        x509.CertificateBuilder()
        .subject_name(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, hosts[0] if hosts else "localhost")]))
        .issuer_name(ca_cert.subject).public_key(key.public_key()).serial_number(x509.random_serial_number())
        .not_valid_before(valid_from).not_valid_after(valid_to)
        .add_extension(x509.SubjectAlternativeName(names), critical=False)
        .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
        .add_extension(x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH]), critical=False)
        .sign(ca_key, hashes.SHA256())
    )
    _write_private(directory / SERVER_KEY, key.private_bytes(pem, *key_format))
    (directory / SERVER_CERT).write_bytes(cert.public_bytes(pem))
    return {"ca": directory / CA_CERT, "cert": directory / SERVER_CERT, "key": directory / SERVER_KEY}


@dataclasses.dataclass(frozen=True)
class ServerTLS:
    """The server's certificate chain and key (PEM bytes)."""

    cert: bytes
    key: bytes

    @classmethod
    def load(cls, directory: str | os.PathLike) -> "ServerTLS":
        directory = Path(directory)
        missing = [n for n in (SERVER_CERT, SERVER_KEY) if not (directory / n).exists()]
        if missing:
            raise WildwalkError(f"TLS directory {directory} lacks {', '.join(missing)}: create it with "
                                f"`wildwalk serve --init-tls {directory}`")
        return cls((directory / SERVER_CERT).read_bytes(), (directory / SERVER_KEY).read_bytes())


# ---------------------------------------------------------------------------------------------------- tokens
def new_token() -> str:
    return secrets.token_urlsafe(32)


def read_token_file(path: str | os.PathLike) -> str:
    """A robot's own token file: the token on its first non-empty line."""
    path = Path(path)
    try:
        lines = [line.strip() for line in path.read_text().splitlines() if line.strip()]
    except OSError as exc:
        raise WildwalkError(f"cannot read token file {path}: {exc}") from exc
    if not lines:
        raise WildwalkError(f"token file {path} is empty")
    return lines[0].split()[-1]  # also accepts a "<name> <token>" line


def _parse_tokens(path: Path) -> dict[str, str]:
    """token -> robot name, from ``<name> <token>`` lines (``#`` comments and blank lines ignored)."""
    tokens: dict[str, str] = {}
    for number, line in enumerate(path.read_text().splitlines(), 1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        parts = line.split()
        if len(parts) != 2 or not _NAME.match(parts[0]):
            raise WildwalkError(f"{path}:{number}: expected '<robot name> <token>', got {line!r}")
        tokens[parts[1]] = parts[0]
    return tokens


def add_robot(tokens_file: str | os.PathLike, name: str, robot_token_file: str | os.PathLike | None = None) -> str:
    """Give robot ``name`` a new token: append it to the learner's tokens file (replacing an old one of that name)
    and, if asked, write it to ``robot_token_file`` (0600) to copy onto the robot. Returns the token."""
    if not _NAME.match(name):
        raise WildwalkError(f"robot name {name!r} must be 1-64 letters, digits, '.', '_' or '-'")
    path = Path(tokens_file)
    lines = [line for line in (path.read_text().splitlines() if path.exists() else [])
             if line.split("#", 1)[0].split()[:1] != [name]]
    token = new_token()
    lines.append(f"{name} {token}")
    path.parent.mkdir(parents=True, exist_ok=True)
    _write_private(path, ("\n".join(lines) + "\n").encode())
    if robot_token_file is not None:
        Path(robot_token_file).parent.mkdir(parents=True, exist_ok=True)
        _write_private(Path(robot_token_file), (token + "\n").encode())
    return token


def revoke_robot(tokens_file: str | os.PathLike, name: str) -> bool:
    """Remove robot ``name``'s token; True if it had one. A running server refuses it from its next call on."""
    path = Path(tokens_file)
    if not path.exists():
        return False
    lines = path.read_text().splitlines()
    kept = [line for line in lines if line.split("#", 1)[0].split()[:1] != [name]]
    _write_private(path, ("\n".join(kept) + "\n").encode() if kept else b"")
    return len(kept) != len(lines)


class TokenFile:
    """The learner's view of its tokens file, re-read whenever the file changes (size, mtime or inode)."""

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self._lock = threading.Lock()
        self._stamp: tuple | None = None
        self._tokens: dict[str, str] = {}
        if not self.path.exists():
            raise WildwalkError(f"tokens file {self.path} does not exist: add a robot with "
                                f"`wildwalk serve --add-robot NAME --tokens {self.path}`")
        self._refresh()

    def _refresh(self) -> None:
        try:
            st = self.path.stat()
            stamp = (st.st_ino, st.st_size, st.st_mtime_ns)
        except FileNotFoundError:
            stamp = None
        if stamp == self._stamp:
            return
        # A file that is missing or unreadable accepts nobody (fail closed) until it is fixed.
        self._tokens = _parse_tokens(self.path) if stamp is not None else {}
        self._stamp = stamp

    def robot_for(self, token: str) -> str | None:
        """The robot name a token belongs to, or None if it is unknown or revoked."""
        with self._lock:
            try:
                self._refresh()
            except (OSError, WildwalkError):
                self._tokens, self._stamp = {}, None
            for known, name in self._tokens.items():
                if hmac.compare_digest(known.encode(), token.encode()):
                    return name
        return None

    def names(self) -> list[str]:
        with self._lock:
            self._refresh()
            return sorted(set(self._tokens.values()))
