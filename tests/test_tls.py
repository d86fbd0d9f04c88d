"""The farm over HTTPS served by the coordinator itself (--tls-cert,
--tls-key): workers and the client trust the farm's own CA with --ca-file
and render a tiled job byte for byte like `dusk-render animate`; a worker
or a client that cannot verify the certificate (no --ca-file, another CA)
refuses the coordinator: the worker logs a certificate error and keeps
asking, as it does for a coordinator it cannot reach, but never leases a
task; the client exits 1 with one line saying so.

The CAs and certificates are made here, for 127.0.0.1 and localhost, with
`cryptography`.
"""

from __future__ import annotations

import datetime
import ipaddress
import os
import signal
import subprocess
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
import requests
from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID
from farm import (
    BIN,
    ROOT,
    Coordinator,
    animate_locally,
    client_command,
    dusk,
    files,
    submit,
    wait_until,
)

KEYFRAMES = ROOT / "scenes" / "keyframes.json"


@dataclass
class Pki:
    """A CA's certificate file, and a server certificate and key it signed."""

    ca: Path
    cert: Path
    key: Path


def _name(common_name: str) -> x509.Name:
    return x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, common_name)])


def make_pki(folder: Path, name: str) -> Pki:
    """A throwaway CA `name` and a certificate for 127.0.0.1 and localhost."""
    folder.mkdir(parents=True, exist_ok=True)
    now = datetime.datetime.now(datetime.timezone.utc)
    start, end = now - datetime.timedelta(hours=1), now + datetime.timedelta(days=1)
    ca_key = ec.generate_private_key(ec.SECP256R1())
    ca_cert = (
        x509.CertificateBuilder()
        .subject_name(_name(f"{name} CA"))
        .issuer_name(_name(f"{name} CA"))
        .public_key(ca_key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(start)
        .not_valid_after(end)
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .add_extension(
            x509.KeyUsage(
                digital_signature=False,
                content_commitment=False,
                key_encipherment=False,
                data_encipherment=False,
                key_agreement=False,
                key_cert_sign=True,
                crl_sign=True,
                encipher_only=False,
                decipher_only=False,
            ),
            critical=True,
        )
        .add_extension(
            x509.SubjectKeyIdentifier.from_public_key(ca_key.public_key()),
            critical=False,
        )
        .sign(ca_key, hashes.SHA256())
    )
    key = ec.generate_private_key(ec.SECP256R1())
    cert = (
        x509.CertificateBuilder()
        .subject_name(_name("dusk coordinator"))
        .issuer_name(ca_cert.subject)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(start)
        .not_valid_after(end)
        .add_extension(
            x509.SubjectAlternativeName(
                [
                    x509.IPAddress(ipaddress.ip_address("127.0.0.1")),
                    x509.DNSName("localhost"),
                ]
            ),
            critical=False,
        )
        .add_extension(x509.BasicConstraints(ca=False, path_length=None), True)
        .add_extension(
            x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH]), critical=False
        )
        .add_extension(
            x509.AuthorityKeyIdentifier.from_issuer_public_key(ca_key.public_key()),
            critical=False,
        )
        .sign(ca_key, hashes.SHA256())
    )
    pki = Pki(folder / "ca.pem", folder / "cert.pem", folder / "key.pem")
    pki.ca.write_bytes(ca_cert.public_bytes(serialization.Encoding.PEM))
    pki.cert.write_bytes(cert.public_bytes(serialization.Encoding.PEM))
    pki.key.write_bytes(
        key.private_bytes(
            serialization.Encoding.PEM,
            serialization.PrivateFormat.PKCS8,
            serialization.NoEncryption(),
        )
    )
    pki.key.chmod(0o600)
    return pki


def https_coordinator(data: Path, pki: Pki) -> Coordinator:
    coordinator = Coordinator(
        data, args=["--tls-cert", str(pki.cert), "--tls-key", str(pki.key)]
    ).start()
    # The first line of output is the bare address, as without TLS.
    coordinator.url = coordinator.url.replace("http://", "https://", 1)
    return coordinator


@dataclass
class TlsWorker:
    """A single-threaded `dusk-worker` of an HTTPS coordinator, trusting
    `ca_file` (none: the built-in roots only)."""

    coordinator: Coordinator
    name: str
    ca_file: Path | None
    proc: subprocess.Popen[bytes] | None = None

    @property
    def log(self) -> Path:
        return self.coordinator.data / f"{self.name}.log"

    def start(self) -> TlsWorker:
        env = dict(os.environ, RUST_LOG="info")
        env.pop("DUSK_CA_FILE", None)
        ca = [] if self.ca_file is None else ["--ca-file", str(self.ca_file)]
        with open(self.log, "a") as log:
            self.proc = subprocess.Popen(
                [
                    str(BIN / "dusk-worker"),
                    "--coordinator",
                    self.coordinator.url,
                    "--token-file",
                    str(self.coordinator.token_file("worker")),
                    "--threads",
                    "1",
                    "--name",
                    self.name,
                    "--cache",
                    str(self.coordinator.data / f"cache-{self.name}"),
                    *ca,
                ],
                stdout=subprocess.DEVNULL,
                stderr=log,
                env=env,
            )
        return self

    def text(self) -> str:
        return self.log.read_text() if self.log.exists() else ""

    def stop(self) -> None:
        if self.proc and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            self.proc.wait(timeout=60)


@pytest.fixture
def stop_later() -> Iterator[list[Coordinator | TlsWorker]]:
    """What the test started, stopped at its end (workers first)."""
    started: list[Coordinator | TlsWorker] = []
    yield started
    for thing in reversed(started):
        if isinstance(thing, TlsWorker):
            thing.stop()
        else:
            thing.kill(signal.SIGTERM)


def test_a_tiled_job_over_https_matches_a_local_animation(
    tmp_path: Path, stop_later: list[Coordinator | TlsWorker]
) -> None:
    pki = make_pki(tmp_path / "pki", "farm")
    coordinator = https_coordinator(tmp_path / "farm", pki)
    stop_later.append(coordinator)
    # The client finds the scheme in the address file (dusk --data DIR).
    address = (coordinator.data / "address").read_text().strip()
    assert address == coordinator.url, address
    for i in range(2):
        stop_later.append(TlsWorker(coordinator, f"w{i}", pki.ca).start())

    ca = ("--ca-file", str(pki.ca))
    job = submit(
        coordinator,
        *ca,
        str(KEYFRAMES),
        "--frames",
        "0-19x5",
        "--size",
        "48x40",
        "--tile",
        "20",
        "--wait",
    )
    dusk(coordinator, *ca, "fetch", str(job), "--out", str(tmp_path / "farm_frames"))
    animate_locally(KEYFRAMES, tmp_path / "local", "0-19x5", "48x40")
    local, remote = files(tmp_path / "local"), files(tmp_path / "farm_frames")
    assert sorted(remote) == ["0000.png", "0005.png", "0010.png", "0015.png"]
    assert remote == local
    status = dusk(coordinator, *ca, "status", str(job), "--json").stdout
    assert '"state": "done"' in status
    # Both workers took part over HTTPS.
    logs = [w.text() for w in stop_later if isinstance(w, TlsWorker)]
    assert all("tile uploaded" in text for text in logs), logs


def test_workers_and_the_client_refuse_a_certificate_they_cannot_verify(
    tmp_path: Path, stop_later: list[Coordinator | TlsWorker]
) -> None:
    pki = make_pki(tmp_path / "pki", "farm")
    other = make_pki(tmp_path / "other", "other")
    coordinator = https_coordinator(tmp_path / "farm", pki)
    stop_later.append(coordinator)
    ca = ("--ca-file", str(pki.ca))
    # Work for them, submitted by a client that trusts the farm's CA.
    job = submit(coordinator, *ca, str(KEYFRAMES), "--frames", "0", "--size", "16x16")
    untrusting = [
        TlsWorker(coordinator, "no-ca", None).start(),
        TlsWorker(coordinator, "other-ca", other.ca).start(),
    ]
    stop_later.extend(untrusting)

    # Each logs the refused certificate, waits and asks again (as for a
    # coordinator it cannot reach): at least twice, still running.
    def refused_twice() -> bool:
        return all(
            w.text().count("TLS certificate cannot be verified") >= 2
            for w in untrusting
        )

    wait_until("the workers to refuse the certificate twice", refused_twice, 30)
    for w in untrusting:
        text = w.text()
        assert "UnknownIssuer" in text and "--ca-file" in text, text
        assert "leased" not in text and "tile uploaded" not in text, text
        assert w.proc is not None and w.proc.poll() is None, text
    answer = requests.get(
        f"{coordinator.url}/v1/jobs/{job}",
        headers=coordinator.auth("client"),
        verify=str(pki.ca),
        timeout=30,
    )
    tasks = answer.json()["tasks"]
    assert (tasks["leased"], tasks["done"]) == (0, 0), tasks
    # The coordinator saw the handshakes fail, and serves on.
    assert "TLS handshake failed" in coordinator.log.read_text()

    # The client: no CA file, another CA (by flag and by environment).
    for args, env in [
        ((), {}),
        (("--ca-file", str(other.ca)), {}),
        ((), {"DUSK_CA_FILE": str(other.ca)}),
    ]:
        result = refused_client(coordinator, args, env)
        assert result.returncode == 1, result
        lines = result.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("dusk: error: "), lines
        assert "TLS certificate cannot be verified" in lines[0], lines
        assert coordinator.url in lines[0], lines
        if env:
            assert "from DUSK_CA_FILE" in lines[0], lines

    # A CA file that is not one is named.
    bogus = tmp_path / "bogus.pem"
    bogus.write_text("not a certificate\n")
    result = refused_client(coordinator, ("--ca-file", str(bogus)), {})
    assert result.returncode == 1 and str(bogus) in result.stderr, result


def refused_client(
    coordinator: Coordinator, args: tuple[str, ...], env: dict[str, str]
) -> subprocess.CompletedProcess[str]:
    """`dusk jobs` with `args` and `env` added, not checked."""
    command, base = client_command(coordinator, *args, "jobs")
    base.pop("DUSK_CA_FILE", None)
    return subprocess.run(
        command,
        env={**base, **env},
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
