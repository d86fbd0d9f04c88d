"""What a module of ``dusk`` subcommands hands :mod:`dusk.cli`: the context
its handlers need and the shape of its ``COMMANDS`` list (shared by
:mod:`dusk.cli_frames` and :mod:`dusk.cli_workers`)."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from typing import Protocol

from .client import Client


class HasClient(Protocol):
    """What the commands need of the CLI's context."""

    def client(self) -> Client: ...


#: name, help, arguments, handler, as :data:`dusk.cli.COMMANDS` takes them.
Commands = list[
    tuple[
        str,
        str,
        Callable[[argparse.ArgumentParser], None],
        Callable[[argparse.Namespace, HasClient], int],
    ]
]
