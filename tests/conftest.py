"""Fixtures for the tests in tests/: a real PostgreSQL (`postgres`) and a
real S3 server (`s3`), each a fresh instance of deploy/local/services.py in
the test's tmp_path, stopped when the test ends (tests may stop, restart or
kill them).

Without the servers' programs the tests that use them are skipped, or fail
when DUSK_REQUIRE_SERVICES=1 (as `make test` sets it): `make postgres`
installs PostgreSQL, `make tools` builds the S3 server.

Tests marked `infra` take those servers down under a running farm (a
PostgreSQL restart, an S3 outage): `make e2e` leaves them out, `make
test-infra` runs them.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "deploy" / "local"))
import services  # noqa: E402


def pytest_configure(config: pytest.Config) -> None:
    # Verification's random checks would hand tests' workers leases they
    # do not expect: off unless a test turns it on (test_verification.py).
    os.environ.setdefault("DUSK_VERIFY_FRACTION", "0")
    config.addinivalue_line(
        "markers",
        "infra: takes PostgreSQL or S3 down under a running farm (make test-infra)",
    )


def require(find: Callable[[], Path]) -> None:
    """Skips the test if `find` finds no program, or fails it when
    DUSK_REQUIRE_SERVICES=1."""
    try:
        find()
        return
    except services.MissingBinary as e:
        message = str(e)
    if os.environ.get("DUSK_REQUIRE_SERVICES") == "1":
        pytest.fail(f"{message} (DUSK_REQUIRE_SERVICES=1)", pytrace=False)
    pytest.skip(message)


@pytest.fixture(scope="session")
def postgres_template(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A stopped cluster, initdb'd once per session, that each `postgres`
    starts as a copy of (copying is much faster than initdb)."""
    require(services.require_pg_bindir)
    return services.make_template(tmp_path_factory.mktemp("postgres-template"))


@pytest.fixture
def postgres(postgres_template: Path, tmp_path: Path) -> Iterator[services.Postgres]:
    """A running PostgreSQL of the test's own: `.url`, `.restart()`, `.kill()`."""
    with services.Postgres(tmp_path / "postgres", template=postgres_template) as pg:
        yield pg


@pytest.fixture
def s3(tmp_path: Path) -> Iterator[services.S3Server]:
    """A running S3 server of the test's own with an empty bucket:
    `.endpoint`, `.bucket`, `.env()`, `.stop()`, `.start()`."""
    require(services.require_s3s_fs)
    with services.S3Server(tmp_path / "s3") as server:
        yield server
