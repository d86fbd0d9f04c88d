"""The test services are real servers: PostgreSQL answers SQL over TCP at
its URL and keeps committed data across a restart and a SIGKILL; the S3
server stores objects through a standard S3 client (boto3, path-style) and
still has them after it is stopped and started again."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import boto3
import pytest
from botocore.client import BaseClient
from botocore.config import Config
from botocore.exceptions import ClientError, EndpointConnectionError

import services

SERVICES = Path(services.__file__)


def psql(url: str, sql: str) -> str:
    bindir = services.pg_bindir()
    assert bindir is not None
    return subprocess.run(
        [str(bindir / "psql"), "-X", "-tA", "-v", "ON_ERROR_STOP=1", url, "-c", sql],
        check=True,
        capture_output=True,
        text=True,
        timeout=30,
    ).stdout.strip()


def test_postgres_answers_and_survives_restart_and_kill(
    postgres: services.Postgres,
) -> None:
    port = postgres.port
    assert postgres.url == f"postgres://postgres@127.0.0.1:{port}/dusk"
    assert psql(postgres.url, "select 1") == "1"
    assert psql(postgres.url, "show fsync") == "on"
    assert psql(postgres.url, "show max_connections") == "200"
    assert psql(postgres.url, "show listen_addresses") == "127.0.0.1"
    psql(postgres.url, "create table t (x int); insert into t values (42)")

    postgres.restart()
    assert postgres.port == port
    assert psql(postgres.url, "select x from t") == "42"

    # A crash loses nothing committed: recovery replays the WAL.
    psql(postgres.url, "insert into t values (43)")
    postgres.kill()
    assert postgres.pid is None
    with pytest.raises(subprocess.CalledProcessError):
        psql(postgres.url, "select 1")
    postgres.start()
    assert postgres.port == port
    assert psql(postgres.url, "select string_agg(x::text, ',' order by x) from t") == (
        "42,43"
    )


def client(s3: services.S3Server) -> BaseClient:
    return boto3.client(
        "s3",
        endpoint_url=s3.endpoint,
        aws_access_key_id=s3.access_key,
        aws_secret_access_key=s3.secret_key,
        region_name=s3.region,
        config=Config(s3={"addressing_style": "path"}, retries={"max_attempts": 1}),
    )


def test_s3_stores_objects_and_keeps_them_across_a_restart(
    s3: services.S3Server,
) -> None:
    c = client(s3)
    body = os.urandom(100_000)
    c.put_object(Bucket=s3.bucket, Key="jobs/1/frames/0000.png", Body=body)
    c.put_object(Bucket=s3.bucket, Key="jobs/1/frames/0001.png", Body=b"x")
    head = c.head_object(Bucket=s3.bucket, Key="jobs/1/frames/0000.png")
    assert head["ContentLength"] == len(body)
    got = c.get_object(Bucket=s3.bucket, Key="jobs/1/frames/0000.png")
    assert got["Body"].read() == body
    listed = c.list_objects_v2(Bucket=s3.bucket, Prefix="jobs/1/")
    assert [o["Key"] for o in listed["Contents"]] == [
        "jobs/1/frames/0000.png",
        "jobs/1/frames/0001.png",
    ]
    c.delete_object(Bucket=s3.bucket, Key="jobs/1/frames/0001.png")
    with pytest.raises(ClientError) as missing:
        c.head_object(Bucket=s3.bucket, Key="jobs/1/frames/0001.png")
    assert missing.value.response["ResponseMetadata"]["HTTPStatusCode"] == 404

    port = s3.port
    s3.stop()
    with pytest.raises(EndpointConnectionError):
        c.head_object(Bucket=s3.bucket, Key="jobs/1/frames/0000.png")
    s3.start()
    assert s3.port == port
    got = c.get_object(Bucket=s3.bucket, Key="jobs/1/frames/0000.png")
    assert got["Body"].read() == body


def test_s3_env_is_all_a_client_needs_and_checks_the_key(
    s3: services.S3Server, monkeypatch: pytest.MonkeyPatch
) -> None:
    for key, value in s3.env().items():
        monkeypatch.setenv(key, value)
    c = boto3.session.Session().client(
        "s3", config=Config(s3={"addressing_style": "path"})
    )
    c.put_object(Bucket=s3.bucket, Key="k", Body=b"v")
    assert c.get_object(Bucket=s3.bucket, Key="k")["Body"].read() == b"v"

    monkeypatch.setenv("AWS_SECRET_ACCESS_KEY", "wrong")
    wrong = boto3.session.Session().client(
        "s3",
        config=Config(s3={"addressing_style": "path"}, retries={"max_attempts": 1}),
    )
    with pytest.raises(ClientError) as refused:
        wrong.get_object(Bucket=s3.bucket, Key="k")
    assert refused.value.response["ResponseMetadata"]["HTTPStatusCode"] == 403


def test_run_exports_the_services_and_returns_the_command_status(
    tmp_path: Path, s3: services.S3Server
) -> None:
    # (The s3 fixture only makes this skip or fail where s3s-fs is missing.)
    script = (
        "import os, sys; "
        "print(os.environ['DUSK_TEST_S3_ENDPOINT'], os.environ['DUSK_TEST_S3_BUCKET'], "
        "os.environ['AWS_ENDPOINT_URL'], os.environ['AWS_ACCESS_KEY_ID']); sys.exit(3)"
    )
    result = subprocess.run(
        [
            sys.executable,
            str(SERVICES),
            "run",
            "--s3",
            "--root",
            str(tmp_path / "run"),
            "--",
            sys.executable,
            "-c",
            script,
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 3, result.stderr
    endpoint, bucket, aws_endpoint, key = result.stdout.split()
    assert endpoint.startswith("http://127.0.0.1:") and aws_endpoint == endpoint
    assert (bucket, key) == (services.BUCKET, services.ACCESS_KEY)
    assert (tmp_path / "run" / "s3" / bucket).is_dir()
