"""Where the CLI finds the coordinator and its token."""

from __future__ import annotations

from pathlib import Path

import pytest

from dusk import DuskError
from dusk.config import DEFAULT_URL, normalize_url, require_token, resolve


@pytest.fixture
def data_dir(tmp_path: Path) -> Path:
    """A coordinator data folder that bound a random port."""
    (tmp_path / "address").write_text("127.0.0.1:43121\n")
    (tmp_path / "client.token").write_text("data-token\n")
    return tmp_path


def test_default_url_without_anything() -> None:
    settings = resolve(env={})
    assert settings.urls == (DEFAULT_URL,) and DEFAULT_URL == "http://127.0.0.1:8470"
    assert settings.url_source == "default"
    assert settings.token is None


def test_flag_beats_env_beats_data_address(data_dir: Path) -> None:
    env = {"DUSK_COORDINATOR": "env-host:1"}
    assert resolve("flag-host:2", data=data_dir, env=env).urls == (
        "http://flag-host:2",
    )
    assert resolve(None, data=data_dir, env=env).urls == ("http://env-host:1",)
    assert resolve(None, data=data_dir, env={}).urls == ("http://127.0.0.1:43121",)


def test_data_folder_from_env(data_dir: Path) -> None:
    settings = resolve(env={"DUSK_DATA": str(data_dir)})
    assert settings.urls == ("http://127.0.0.1:43121",)
    assert settings.token == "data-token"


def test_data_folder_without_address_falls_back_to_default(tmp_path: Path) -> None:
    (tmp_path / "client.token").write_text("t")
    assert resolve(data=tmp_path, env={}).urls == (DEFAULT_URL,)


@pytest.mark.parametrize(
    ("given", "url"),
    [
        ("127.0.0.1:8470", "http://127.0.0.1:8470"),
        ("http://127.0.0.1:8470/", "http://127.0.0.1:8470"),
        ("https://farm.example:443", "https://farm.example:443"),
        ("  [::1]:8470\n", "http://[::1]:8470"),
    ],
)
def test_addresses_with_or_without_scheme(given: str, url: str) -> None:
    assert normalize_url(given) == url


def test_address_file_with_scheme(tmp_path: Path) -> None:
    (tmp_path / "address").write_text("http://10.0.0.5:9000")
    (tmp_path / "client.token").write_text("t")
    assert resolve(data=tmp_path, env={}).urls == ("http://10.0.0.5:9000",)


@pytest.mark.parametrize("bad", ["", "ftp://host:1", "http://"])
def test_bad_address_is_an_error(bad: str) -> None:
    with pytest.raises(DuskError, match="address"):
        normalize_url(bad)


def test_token_env_then_file_then_data(data_dir: Path, tmp_path: Path) -> None:
    token_file = tmp_path / "mine.token"
    token_file.write_text("  file-token \n")
    env = {"DUSK_TOKEN": "env-token"}
    assert resolve(token_file=token_file, data=data_dir, env=env).token == "env-token"
    from_file = resolve(token_file=token_file, data=data_dir, env={})
    assert (from_file.token, from_file.token_source) == ("file-token", str(token_file))
    assert resolve(data=data_dir, env={}).token == "data-token"


def test_empty_env_counts_as_unset(data_dir: Path) -> None:
    settings = resolve(data=data_dir, env={"DUSK_TOKEN": "", "DUSK_COORDINATOR": ""})
    assert settings.token == "data-token"
    assert settings.urls == ("http://127.0.0.1:43121",)


def test_missing_token_file_names_it(tmp_path: Path) -> None:
    missing = tmp_path / "nope.token"
    with pytest.raises(DuskError, match=f"token file {missing} does not exist"):
        resolve(token_file=missing, env={})


def test_empty_token_file_is_an_error(tmp_path: Path) -> None:
    empty = tmp_path / "empty.token"
    empty.write_text("\n")
    with pytest.raises(DuskError, match="is empty"):
        resolve(token_file=empty, env={})


def test_require_token_says_where_tokens_come_from() -> None:
    with pytest.raises(DuskError, match="DUSK_TOKEN.*--token-file.*client.token"):
        require_token(resolve(env={}))


def test_data_folder_without_token_names_the_file(tmp_path: Path) -> None:
    with pytest.raises(
        DuskError, match=f"token file {tmp_path / 'client.token'} does not exist"
    ):
        resolve(data=tmp_path, env={})
