"""HTTPS: --ca-file / DUSK_CA_FILE / Client(ca_file=...) add a CA to certifi's
roots; a certificate that cannot be verified is one clear error, not retried.

The server is a real one on loopback (``http.server`` behind ``ssl``), with a
CA and certificate made here with ``cryptography``.
"""

from __future__ import annotations

import datetime
import ipaddress
import json
import os
import ssl
import stat
import threading
from collections.abc import Iterator
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import certifi
import pytest

from dusk import Client, DuskError, cli
from dusk.config import resolve
from dusk.http import ca_bundle

x509 = pytest.importorskip("cryptography.x509")
from cryptography.hazmat.primitives import hashes, serialization  # noqa: E402
from cryptography.hazmat.primitives.asymmetric import ec  # noqa: E402
from cryptography.x509.oid import NameOID  # noqa: E402


def _name(text: str) -> x509.Name:
    return x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, text)])


def make_pki(folder: Path, name: str) -> tuple[Path, Path, Path]:
    """A CA named ``name`` and a certificate it signed for 127.0.0.1:
    (CA file, certificate file, key file), PEM."""
    folder.mkdir(parents=True, exist_ok=True)
    now = datetime.datetime.now(datetime.timezone.utc)
    start, end = now - datetime.timedelta(hours=1), now + datetime.timedelta(days=1)
    ca_key = ec.generate_private_key(ec.SECP256R1())
    ca = (
        x509.CertificateBuilder()
        .subject_name(_name(f"{name} CA"))
        .issuer_name(_name(f"{name} CA"))
        .public_key(ca_key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(start)
        .not_valid_after(end)
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .add_extension(
            x509.SubjectKeyIdentifier.from_public_key(ca_key.public_key()), False
        )
        .sign(ca_key, hashes.SHA256())
    )
    key = ec.generate_private_key(ec.SECP256R1())
    cert = (
        x509.CertificateBuilder()
        .subject_name(_name("coordinator"))
        .issuer_name(ca.subject)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(start)
        .not_valid_after(end)
        .add_extension(
            x509.SubjectAlternativeName(
                [x509.IPAddress(ipaddress.ip_address("127.0.0.1"))]
            ),
            critical=False,
        )
        .add_extension(
            x509.AuthorityKeyIdentifier.from_issuer_public_key(ca_key.public_key()),
            False,
        )
        .sign(ca_key, hashes.SHA256())
    )
    paths = folder / "ca.pem", folder / "cert.pem", folder / "key.pem"
    paths[0].write_bytes(ca.public_bytes(serialization.Encoding.PEM))
    paths[1].write_bytes(cert.public_bytes(serialization.Encoding.PEM))
    paths[2].write_bytes(
        key.private_bytes(
            serialization.Encoding.PEM,
            serialization.PrivateFormat.PKCS8,
            serialization.NoEncryption(),
        )
    )
    return paths


class Health(BaseHTTPRequestHandler):
    """``GET /v1/health`` and an empty ``GET /v1/jobs``; requests counted."""

    requests = 0

    def do_GET(self) -> None:  # noqa: N802 (http.server's name)
        type(self).requests += 1
        answer = {"jobs": []} if self.path == "/v1/jobs" else {"status": "ok"}
        body = json.dumps(answer).encode()
        self.send_response(200)
        self.send_header("Content-Type", "application/json")
        self.send_header("Content-Length", str(len(body)))
        self.end_headers()
        self.wfile.write(body)

    def log_message(self, format: str, *args: object) -> None:
        pass


@pytest.fixture
def farm(tmp_path: Path) -> Iterator[tuple[str, Path]]:
    """An HTTPS server on loopback: its URL and its CA's file."""
    ca, cert, key = make_pki(tmp_path / "pki", "farm")
    context = ssl.SSLContext(ssl.PROTOCOL_TLS_SERVER)
    context.load_cert_chain(cert, key)
    server = ThreadingHTTPServer(("127.0.0.1", 0), Health)
    server.socket = context.wrap_socket(server.socket, server_side=True)
    thread = threading.Thread(
        target=server.serve_forever, kwargs={"poll_interval": 0.05}, daemon=True
    )
    thread.start()
    Health.requests = 0
    yield f"https://127.0.0.1:{server.server_address[1]}", ca
    server.shutdown()
    server.server_close()


def test_ca_file_comes_from_the_flag_else_the_environment() -> None:
    env = {"DUSK_CA_FILE": "/env/ca.pem"}
    flag = resolve(env=env, ca_file="/flag/ca.pem")
    assert (flag.ca_file, flag.ca_source) == ("/flag/ca.pem", "--ca-file")
    from_env = resolve(env=env)
    assert (from_env.ca_file, from_env.ca_source) == ("/env/ca.pem", "DUSK_CA_FILE")
    assert resolve(env={"DUSK_CA_FILE": ""}).ca_file is None
    assert resolve(env={}).ca_file is None


def test_the_bundle_is_certifis_roots_and_the_ca_private_and_removed(
    tmp_path: Path,
) -> None:
    ca, _, _ = make_pki(tmp_path, "farm")
    bundle = Path(ca_bundle(ca))
    try:
        text = bundle.read_bytes()
        assert text.startswith(Path(certifi.where()).read_bytes().rstrip(b"\n"))
        assert text.endswith(ca.read_bytes())
        assert stat.S_IMODE(bundle.stat().st_mode) == 0o600
    finally:
        bundle.unlink()
    client = Client("https://127.0.0.1:1", "t", ca_file=ca)
    made = client.http.verify
    assert made is not None and Path(made).exists()
    client.close()
    assert not Path(made).exists()


@pytest.mark.parametrize(
    ("content", "expected"),
    [
        (None, "does not exist"),
        ("hello\n", "is not usable"),
        (
            "-----BEGIN CERTIFICATE-----\nAAAA\n-----END CERTIFICATE-----\n",
            "is not usable",
        ),
    ],
)
def test_a_bad_ca_file_is_named(
    tmp_path: Path, content: str | None, expected: str
) -> None:
    path = tmp_path / "ca.pem"
    if content is not None:
        path.write_text(content)
    with pytest.raises(DuskError) as caught:
        Client("https://127.0.0.1:1", "t", ca_file=path)
    assert str(path) in str(caught.value) and expected in str(caught.value)
    assert caught.value.code == "bad_config"


def test_the_ca_file_is_trusted_beside_certifi(
    farm: tuple[str, Path], monkeypatch: pytest.MonkeyPatch
) -> None:
    url, ca = farm
    # requests lets this beat a session's own `verify`; not ours.
    monkeypatch.setenv("REQUESTS_CA_BUNDLE", certifi.where())
    with Client(url, None, ca_file=ca) as client:
        assert client.health()["status"] == "ok"


def test_an_unverified_certificate_is_one_clear_error_not_retried(
    farm: tuple[str, Path], tmp_path: Path
) -> None:
    url, _ = farm
    other, _, _ = make_pki(tmp_path / "other", "other")
    for ca_file in (None, other):
        with Client(url, None, ca_file=ca_file, backoff=5) as client:
            with pytest.raises(DuskError) as caught:
                client.health()  # a retried read: not retried for this
        message = str(caught.value)
        assert f"cannot reach the coordinator at {url}" in message, message
        assert "TLS certificate cannot be verified" in message, message
        assert "--ca-file" in message, message
    assert Health.requests == 0


def test_the_cli_says_where_the_ca_file_came_from(
    farm: tuple[str, Path],
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    url, ca = farm
    other, _, _ = make_pki(tmp_path / "other", "other")
    for name in ("DUSK_DATA", "DUSK_COORDINATOR"):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("DUSK_TOKEN", "t")
    monkeypatch.setenv("DUSK_CA_FILE", str(other))
    assert cli.main(["--coordinator", url, "jobs"]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("dusk: error: ") and len(err.splitlines()) == 1, err
    assert f"(CA file {other} from DUSK_CA_FILE)" in err, err
    # The flag wins over the environment.
    assert cli.main(["--coordinator", url, "--ca-file", str(ca), "jobs"]) == 0
    assert capsys.readouterr().err == ""
    assert Health.requests == 1
    assert os.environ["DUSK_CA_FILE"] == str(other)
