"""Where the coordinator is and which token to show it.

The CLI takes both from flags, the environment, or the coordinator's data
folder, in a fixed order so a user can tell which one won:

URL
    ``--coordinator URL``, else ``$DUSK_COORDINATOR``, else the ``address``
    file in the data folder (``--data DIR`` or ``$DUSK_DATA``; the
    coordinator writes the address it bound there, e.g. ``127.0.0.1:43121``),
    else ``http://127.0.0.1:8470``, the coordinator's default. The flag and
    the variable may list several coordinators, comma-separated: replicas
    of one farm, tried in order (see :mod:`dusk.http`); the address file
    names the one coordinator that wrote it.
Token
    ``$DUSK_TOKEN``, else the file ``--token-file FILE``, else
    ``DIR/client.token`` in the data folder.
CA file
    ``--ca-file FILE``, else ``$DUSK_CA_FILE``: a PEM CA certificate (or a
    bundle) trusted for ``https://`` coordinators besides the built-in roots
    (certifi's), e.g. the CA that signed the coordinator's ``--tls-cert``;
    none by default.

Addresses may be given with or without ``http://``; a coordinator that
serves HTTPS itself writes ``https://HOST:PORT`` to its address file.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import urlsplit

from .errors import DuskError

DEFAULT_URL = "http://127.0.0.1:8470"


@dataclass(frozen=True)
class Settings:
    """The resolved URLs and token, and where each came from (for messages).

    ``urls`` has one coordinator, or several replicas in the order to try
    them.
    """

    urls: tuple[str, ...]
    url_source: str
    token: str | None
    token_source: str | None
    ca_file: str | None = None
    ca_source: str | None = None


def normalize_url(address: str) -> str:
    """``127.0.0.1:8470`` or ``http://127.0.0.1:8470/`` as ``http://127.0.0.1:8470``."""
    text = address.strip()
    if not text:
        raise DuskError(None, "bad_config", "the coordinator address is empty")
    if "://" not in text:
        text = "http://" + text
    parts = urlsplit(text)
    if parts.scheme not in ("http", "https") or not parts.netloc:
        raise DuskError(
            None,
            "bad_config",
            f"coordinator address {address!r}: expected HOST:PORT or http://HOST:PORT",
        )
    return text.rstrip("/")


def coordinator_urls(coordinators: str | Sequence[str]) -> tuple[str, ...]:
    """``"a:1,b:2"`` or ``["a:1", "b:2"]`` as normalized URLs, in order.

    One address is a list of one. An empty element (``"a:1,,b:2"``), an
    element that is not a string, or one with a comma in a list is an error
    that names it.
    """
    if isinstance(coordinators, str):
        parts = coordinators.split(",")
        given = repr(coordinators)
    else:
        parts = list(coordinators)
        given = repr(parts)
        for part in parts:
            if not isinstance(part, str):
                raise DuskError(
                    None,
                    "bad_config",
                    f"coordinator addresses {given}: {part!r} is not a string",
                )
            if "," in part:
                raise DuskError(
                    None,
                    "bad_config",
                    f"coordinator addresses {given}: {part!r}: one address per list item",
                )
    if not parts:
        raise DuskError(None, "bad_config", "the list of coordinators is empty")
    urls = []
    for position, part in enumerate(parts, 1):
        if not part.strip():
            raise DuskError(
                None,
                "bad_config",
                f"coordinator addresses {given}: address {position} of {len(parts)} is empty",
            )
        urls.append(normalize_url(part))
    return tuple(urls)


def resolve(
    coordinator: str | None = None,
    token_file: str | os.PathLike[str] | None = None,
    data: str | os.PathLike[str] | None = None,
    env: Mapping[str, str] | None = None,
    ca_file: str | os.PathLike[str] | None = None,
) -> Settings:
    """Resolve the URL, token and CA file from the flags' values and ``env``.

    ``env`` defaults to ``os.environ``; empty variables count as unset. A
    token that is named (by flag or the data folder) but cannot be read is
    an error; no token at all gives ``token=None``, for the caller to
    refuse with :func:`require_token` when it needs one. The CA file is
    only named here; it is read when a client is made.
    """
    env = os.environ if env is None else env
    data_dir = data if data is not None else env.get("DUSK_DATA") or None
    urls, url_source = _resolve_urls(coordinator, env, data_dir)
    token, token_source = _resolve_token(token_file, env, data_dir)
    ca, ca_source = _resolve_ca_file(ca_file, env)
    return Settings(
        urls=urls,
        url_source=url_source,
        token=token,
        token_source=token_source,
        ca_file=ca,
        ca_source=ca_source,
    )


def require_token(settings: Settings) -> str:
    """The token, or a DuskError that says every place one may come from."""
    if settings.token is None:
        raise DuskError(
            None,
            "no_token",
            "no client token: set DUSK_TOKEN, pass --token-file FILE, or point "
            "--data (or DUSK_DATA) at the coordinator's data folder with its client.token",
        )
    return settings.token


def _resolve_urls(
    coordinator: str | None,
    env: Mapping[str, str],
    data_dir: str | os.PathLike[str] | None,
) -> tuple[tuple[str, ...], str]:
    if coordinator:
        return coordinator_urls(coordinator), "--coordinator"
    if env.get("DUSK_COORDINATOR"):
        return coordinator_urls(env["DUSK_COORDINATOR"]), "DUSK_COORDINATOR"
    if data_dir is not None:
        address_file = Path(data_dir) / "address"
        # A data folder without an address file is a coordinator that has
        # not started yet (or predates the file): try the default port.
        if address_file.exists():
            address = normalize_url(_read(address_file, "address file"))
            return (address,), str(address_file)
    return (DEFAULT_URL,), "default"


def _resolve_token(
    token_file: str | os.PathLike[str] | None,
    env: Mapping[str, str],
    data_dir: str | os.PathLike[str] | None,
) -> tuple[str | None, str | None]:
    if env.get("DUSK_TOKEN"):
        return env["DUSK_TOKEN"].strip(), "DUSK_TOKEN"
    if token_file is not None:
        return _read_token(Path(token_file)), str(token_file)
    if data_dir is not None:
        path = Path(data_dir) / "client.token"
        return _read_token(path), str(path)
    return None, None


def _resolve_ca_file(
    ca_file: str | os.PathLike[str] | None, env: Mapping[str, str]
) -> tuple[str | None, str | None]:
    if ca_file is not None and str(ca_file):
        return os.fspath(ca_file), "--ca-file"
    if env.get("DUSK_CA_FILE"):
        return env["DUSK_CA_FILE"], "DUSK_CA_FILE"
    return None, None


def _read_token(path: Path) -> str:
    token = _read(path, "token file")
    if not token:
        raise DuskError(None, "no_token", f"token file {path} is empty")
    return token


def _read(path: Path, what: str) -> str:
    try:
        return path.read_text(encoding="utf-8").strip()
    except FileNotFoundError:
        raise DuskError(None, "bad_config", f"{what} {path} does not exist") from None
    except (OSError, UnicodeDecodeError) as err:
        detail = err.strerror if isinstance(err, OSError) and err.strerror else str(err)
        raise DuskError(
            None, "bad_config", f"cannot read {what} {path}: {detail}"
        ) from err
