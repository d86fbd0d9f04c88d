"""A flood of half-open connections: each sends half a request head and
then nothing, and is opened again as soon as the server closes it (used by
tests/test_slow_clients.py and coordinator/benches/flood.py)."""

from __future__ import annotations

import selectors
import socket
import threading

#: Half a request head: never finished.
HALF_HEAD = b"GET /v1/health HTTP/1.1\r\nHost: dusk\r\nX-Slow: "


class Flood:
    """Keeps `size` half-open connections to `port`, reopening each one the
    server closes, on a thread of its own."""

    def __init__(self, port: int, size: int) -> None:
        self.port = port
        self.size = size
        self.selector = selectors.DefaultSelector()
        self.stop = threading.Event()
        self.open = 0
        self.closed_by_server = 0
        self.peak = 0
        self.thread = threading.Thread(target=self._run, daemon=True)

    def __enter__(self) -> Flood:
        self.thread.start()
        return self

    def __exit__(self, *_: object) -> None:
        self.stop.set()
        self.thread.join(timeout=30)

    def _connect(self) -> None:
        s = socket.socket()
        s.setblocking(False)
        s.connect_ex(("127.0.0.1", self.port))
        self.selector.register(s, selectors.EVENT_WRITE, "connecting")
        self.open += 1

    def _drop(self, s: socket.socket) -> None:
        self.selector.unregister(s)
        s.close()
        self.open -= 1

    def _run(self) -> None:
        while not self.stop.is_set():
            # Open in bursts, so that the answers to earlier ones are read.
            for _ in range(min(200, self.size - self.open)):
                self._connect()
            for key, _events in self.selector.select(timeout=0.05):
                s = key.fileobj
                assert isinstance(s, socket.socket)
                if key.data == "connecting":
                    try:
                        s.send(HALF_HEAD)
                    except OSError:
                        self._drop(s)
                        continue
                    self.selector.modify(s, selectors.EVENT_READ, "waiting")
                    self.peak = max(self.peak, self.open)
                    continue
                try:
                    data = s.recv(4096)
                except OSError:
                    data = b""
                if not data:
                    self.closed_by_server += 1
                    self._drop(s)
        for key in list(self.selector.get_map().values()):
            s = key.fileobj
            assert isinstance(s, socket.socket)
            self._drop(s)
