#!/usr/bin/env python3
"""A user-space TCP proxy that makes a network worse: every chunk it
forwards is held back by a random delay (latency, in both directions, with
the byte order kept), and now and then a connection dies mid-stream, after
part of a chunk went through (half the time with a reset, half with a
plain close), which is what a run of lost packets that TCP's retransmits
cannot repair, or a NAT or load balancer dropping the flow, looks like to
the programs at either end. `--lose-answers PUT:2` also cuts short the
first two answers to PUT requests (HTTP/1.1 without pipelining: the first
chunk going back after a request is its answer), so that a server's
answer is lost after it did what it was asked, as when the link dies
just then.

The kernel of the machine the tests run on has no `netem` qdisc, so this
is how tests/test_multihost.py adds latency and connection loss. It cannot
drop or reorder single packets: TCP under it still sees a clean link.

    faultproxy.py --route 127.0.0.1:0=10.231.0.1:8470 [--route ...]
                  [--delay 0.05-0.1] [--drop 0.03] [--lose-answers PUT:2]
                  [--seed 1] [--events FILE] [--max-seconds 900]

prints `LISTEN HOST:PORT TARGET` for each route (port 0 picks a free one),
then `READY`, and serves until SIGTERM or SIGINT (or --max-seconds, so a
forgotten proxy does not outlive its test for long). `--events` gets a
line per connection opened, dropped or closed, and a summary at the end.
Standard library only.
"""

from __future__ import annotations

import argparse
import asyncio
import random
import re
import signal
import socket
import struct
import sys
import time
from collections.abc import Awaitable, Callable, Sequence
from dataclasses import dataclass, field
from typing import TextIO

Handler = Callable[[asyncio.StreamReader, asyncio.StreamWriter], Awaitable[None]]

CHUNK = 65536
REQUEST = re.compile(rb"([A-Z]+) /")
CONNECT_TIMEOUT = 10.0


@dataclass
class Faults:
    """What the proxy does to the traffic: a delay uniform in
    [delay_low, delay_high] seconds a chunk, a chance `drop` that a chunk
    is the one a connection dies at, and for each HTTP method in
    `lose_answers`, how many more answers to such requests are cut short
    (the connection dies in the answer's first chunk, after the server
    has done what it was asked)."""

    delay_low: float
    delay_high: float
    drop: float
    rng: random.Random
    lose_answers: dict[str, int] = field(default_factory=dict)


@dataclass
class Stats:
    connections: int = 0
    chunks: int = 0
    bytes: int = 0
    drops: int = 0
    lost_answers: int = 0
    refused: int = 0


class Connection:
    """One proxied connection: the client's streams and the target's."""

    def __init__(
        self,
        number: int,
        client: tuple[asyncio.StreamReader, asyncio.StreamWriter],
        target: tuple[asyncio.StreamReader, asyncio.StreamWriter],
    ) -> None:
        self.number = number
        self.client = client
        self.target = target
        self.dead = False
        # The method of the last request seen going up (HTTP/1.1 without
        # pipelining: the next answer down is its answer).
        self.request: str | None = None

    def kill(self, reset: bool) -> None:
        """Both sides at once: with a reset (RST) or a close (FIN)."""
        if self.dead:
            return
        self.dead = True
        for _, writer in (self.client, self.target):
            try:
                if reset:
                    sock = writer.get_extra_info("socket")
                    if sock is not None:
                        sock.setsockopt(
                            socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0)
                        )
                    writer.transport.abort()
                else:
                    writer.close()
            except OSError:
                pass


class Proxy:
    def __init__(self, faults: Faults, events: TextIO | None) -> None:
        self.faults = faults
        self.events = events
        self.stats = Stats()
        self.started = time.monotonic()

    def log(self, line: str) -> None:
        if self.events is not None:
            self.events.write(f"{time.monotonic() - self.started:.3f} {line}\n")
            self.events.flush()

    def handler(self, target: tuple[str, int], route: str) -> Handler:
        """The connection handler of one route, for asyncio.start_server."""

        async def handle(
            reader: asyncio.StreamReader, writer: asyncio.StreamWriter
        ) -> None:
            await self.connection(reader, writer, target, route)

        return handle

    async def connection(
        self,
        reader: asyncio.StreamReader,
        writer: asyncio.StreamWriter,
        target: tuple[str, int],
        route: str,
    ) -> None:
        self.stats.connections += 1
        number = self.stats.connections
        try:
            upstream = await asyncio.wait_for(
                asyncio.open_connection(*target), CONNECT_TIMEOUT
            )
        except (OSError, asyncio.TimeoutError) as e:
            # As the target would: the client sees its connection reset.
            self.stats.refused += 1
            self.log(f"refused conn={number} route={route}: {e!r}")
            sock = writer.get_extra_info("socket")
            if sock is not None:
                sock.setsockopt(
                    socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0)
                )
            writer.transport.abort()
            return
        self.log(f"open conn={number} route={route}")
        conn = Connection(number, (reader, writer), upstream)
        sent = await asyncio.gather(
            self.pipe(conn, "up", reader, upstream[1]),
            self.pipe(conn, "down", upstream[0], writer),
        )
        if not conn.dead:
            conn.kill(reset=False)
        self.log(f"close conn={number} up={sent[0]} down={sent[1]}")

    async def pipe(
        self,
        conn: Connection,
        direction: str,
        source: asyncio.StreamReader,
        sink: asyncio.StreamWriter,
    ) -> int:
        """Copies `source` to `sink`, each chunk delayed, until the end,
        an error, or the chunk the connection dies at; the bytes sent."""
        loop = asyncio.get_running_loop()
        queue: asyncio.Queue[tuple[float, bytes, int | None] | None] = asyncio.Queue()
        faults = self.faults

        async def receive() -> None:
            last = 0.0
            try:
                while not conn.dead:
                    data = await source.read(CHUNK)
                    if not data:
                        break
                    delay = faults.rng.uniform(faults.delay_low, faults.delay_high)
                    # Never before the chunk ahead of it: latency, in order.
                    last = max(last, loop.time() + delay)
                    cut = None
                    if faults.rng.random() < faults.drop:
                        cut = faults.rng.randrange(len(data))
                    if direction == "up" and (method := REQUEST.match(data)):
                        conn.request = method.group(1).decode()
                    elif (
                        direction == "down"
                        and data.startswith(b"HTTP/")
                        and faults.lose_answers.get(conn.request or "", 0) > 0
                    ):
                        faults.lose_answers[conn.request or ""] -= 1
                        self.stats.lost_answers += 1
                        self.log(f"lose answer conn={conn.number} to={conn.request}")
                        cut = faults.rng.randrange(len(data))
                    await queue.put((last, data, cut))
                    if cut is not None:
                        return
            except OSError:
                pass
            finally:
                await queue.put(None)

        reader = asyncio.create_task(receive())
        sent = 0
        try:
            while (item := await queue.get()) is not None:
                at, data, cut = item
                await asyncio.sleep(max(0.0, at - loop.time()))
                if conn.dead:
                    break
                part = data if cut is None else data[:cut]
                sink.write(part)
                await sink.drain()
                sent += len(part)
                self.stats.chunks += 1
                self.stats.bytes += len(part)
                if cut is not None:
                    reset = faults.rng.random() < 0.5
                    self.stats.drops += 1
                    self.log(
                        f"drop conn={conn.number} dir={direction} "
                        f"how={'reset' if reset else 'close'} "
                        f"after={sent} cut={cut}/{len(data)}"
                    )
                    conn.kill(reset)
                    break
            else:
                # The source ended: pass the half-close on.
                if not conn.dead and sink.can_write_eof():
                    sink.write_eof()
        except OSError:
            conn.kill(reset=True)
        finally:
            reader.cancel()
            try:
                await reader
            except asyncio.CancelledError:
                pass
        return sent


def address(text: str) -> tuple[str, int]:
    host, _, port = text.rpartition(":")
    if not host or not port.isdigit():
        raise argparse.ArgumentTypeError(f"not HOST:PORT: {text!r}")
    return host, int(port)


def route(text: str) -> tuple[tuple[str, int], tuple[str, int]]:
    listen, sep, target = text.partition("=")
    if not sep:
        raise argparse.ArgumentTypeError(f"not LISTEN=TARGET: {text!r}")
    return address(listen), address(target)


def delay(text: str) -> tuple[float, float]:
    low, _, high = text.partition("-")
    try:
        pair = (float(low), float(high or low))
    except ValueError:
        raise argparse.ArgumentTypeError(f"not SECONDS or LOW-HIGH: {text!r}")
    if not 0 <= pair[0] <= pair[1]:
        raise argparse.ArgumentTypeError(f"a delay of {text!r} seconds")
    return pair


def lose(text: str) -> tuple[str, int]:
    method, _, count = text.partition(":")
    if not method.isalpha() or not count.isdigit():
        raise argparse.ArgumentTypeError(f"not METHOD:N: {text!r}")
    return method.upper(), int(count)


async def run(args: argparse.Namespace, events: TextIO | None) -> Stats:
    faults = Faults(
        args.delay[0],
        args.delay[1],
        args.drop,
        random.Random(args.seed),
        dict(args.lose_answers),
    )
    proxy = Proxy(faults, events)
    servers = []
    for (host, port), target in args.route:
        handle = proxy.handler(target, f"{target[0]}:{target[1]}")
        server = await asyncio.start_server(handle, host, port)
        servers.append(server)
        bound = server.sockets[0].getsockname()
        print(f"LISTEN {bound[0]}:{bound[1]} {target[0]}:{target[1]}")
    print("READY", flush=True)
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGTERM, signal.SIGINT):
        loop.add_signal_handler(sig, stop.set)
    try:
        await asyncio.wait_for(stop.wait(), args.max_seconds)
    except asyncio.TimeoutError:
        proxy.log(f"stopping after --max-seconds {args.max_seconds}")
    for server in servers:
        server.close()
    s = proxy.stats
    proxy.log(
        f"summary connections={s.connections} chunks={s.chunks} bytes={s.bytes} "
        f"drops={s.drops} lost_answers={s.lost_answers} refused={s.refused}"
    )
    return s


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="faultproxy.py", description="A TCP proxy that delays and drops."
    )
    parser.add_argument(
        "--route",
        type=route,
        action="append",
        required=True,
        metavar="LISTEN=TARGET",
        help="HOST:PORT to listen on = HOST:PORT to forward to (repeatable)",
    )
    parser.add_argument(
        "--delay",
        type=delay,
        default=(0.0, 0.0),
        metavar="LOW-HIGH",
        help="seconds each chunk is held back, uniform in LOW-HIGH (default 0)",
    )
    parser.add_argument(
        "--drop",
        type=float,
        default=0.0,
        help="chance that a chunk is where its connection dies (default 0)",
    )
    parser.add_argument(
        "--lose-answers",
        type=lose,
        action="append",
        default=[],
        metavar="METHOD:N",
        help="cut short the first N answers to METHOD requests (repeatable)",
    )
    parser.add_argument("--seed", type=int, default=1, help="random seed")
    parser.add_argument("--events", help="append a line per event to this file")
    parser.add_argument(
        "--max-seconds", type=float, default=900.0, help="stop after this long"
    )
    args = parser.parse_args(argv)
    if not 0 <= args.drop < 1:
        parser.error(f"--drop {args.drop}: a chance in [0, 1)")
    events = open(args.events, "a") if args.events else None
    try:
        asyncio.run(run(args, events))
    finally:
        if events is not None:
            events.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
