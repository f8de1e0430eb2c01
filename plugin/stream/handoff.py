"""Connections handed from `diviseme serve`'s parent to the worker with the fewest open.

The parent listens and accepts; each connection's socket goes over a Unix socket pair
(SCM_RIGHTS) to the worker process with the fewest connections open, the least recently
chosen among equals, and that worker's asyncio loop serves it as if it had accepted it.
A live-audio stream costs a worker a steady share of a core for as long as it lasts, so an
uneven spread is what makes a tail: SO_REUSEPORT spreads connections by a hash of their
addresses, which puts 7 or more of 10 streams on one of two workers about a third of the
time, and 7 live streams saturate one core where 5 do not (docs/real-time.md, Workers).

A worker counts the connections it has seen close in a shared array; the parent counts
those it handed over, so the difference is exact even for a connection still in flight.
"""

from __future__ import annotations

import asyncio
import contextlib
import selectors
import socket
from collections.abc import Callable, Sequence

__all__ = ["Dispatcher", "serve_handed"]

#: how long the parent waits on a worker's channel before it tries the next worker
SEND_TIMEOUT_S = 2.0


class Dispatcher:
    """The parent's side: accept on ``listener`` and hand each connection over ``channels``
    (one per worker) to the live worker with the fewest open. ``closed[i]`` is the count of
    worker i's connections that have closed (a shared array the workers add to)."""

    def __init__(self, listener: socket.socket, channels: Sequence[socket.socket],
                 closed, alive: Callable[[int], bool]):
        self.listener, self.channels, self.closed, self.alive = listener, channels, closed, alive
        self.handed = [0] * len(channels)
        self._next = 0  # where the tie-break starts: the worker after the last one chosen
        for channel in channels:
            channel.settimeout(SEND_TIMEOUT_S)

    def open_count(self, i: int) -> int:
        return self.handed[i] - self.closed[i]

    def order(self) -> list[int]:
        """Live workers, fewest open connections first, ties from the one after the last
        chosen."""
        n = len(self.channels)
        live = [i for i in range(n) if self.alive(i)]
        return sorted(live, key=lambda i: (self.open_count(i), (i - self._next) % n))

    def hand(self, conn: socket.socket) -> int | None:
        """Give ``conn`` to a worker; returns its index (None: no worker took it, and the
        connection is closed)."""
        try:
            for i in self.order():
                try:
                    socket.send_fds(self.channels[i], [b"c"], [conn.fileno()])
                except OSError:  # that worker is gone or stuck: the next one
                    continue
                self.handed[i] += 1
                self._next = (i + 1) % len(self.channels)
                return i
            return None
        finally:
            conn.close()  # the worker holds its own descriptor now

    def run(self, running: Callable[[], bool]) -> None:
        """Accept and hand over while ``running()``; a signal's exception ends it."""
        self.listener.setblocking(False)
        with selectors.DefaultSelector() as sel:
            sel.register(self.listener, selectors.EVENT_READ)
            while running():
                if not sel.select(timeout=0.5):
                    continue
                while True:
                    try:
                        conn, _addr = self.listener.accept()
                    except (BlockingIOError, InterruptedError):
                        break
                    except OSError:  # the client gave up before it was accepted, or no fds
                        break
                    conn.setblocking(True)
                    self.hand(conn)


async def serve_handed(channel: socket.socket, factory: Callable[[], asyncio.Protocol],
                       closed, index: int, stop: asyncio.Event) -> None:
    """The worker's side: serve every connection that arrives over ``channel`` with the
    protocol ``factory`` makes (the websockets server's), adding 1 to ``closed[index]`` as
    each one closes; set ``stop`` once the parent's end is closed."""
    loop = asyncio.get_running_loop()
    channel.setblocking(False)

    async def serve(sock: socket.socket) -> None:
        try:
            _transport, protocol = await loop.connect_accepted_socket(factory, sock)
        except OSError:
            sock.close()
            _closed()
            return
        protocol.connection_lost_waiter.add_done_callback(lambda _done: _closed())

    def _closed() -> None:
        closed[index] += 1

    def readable() -> None:
        try:
            message, fds, _flags, _addr = socket.recv_fds(channel, 16, 16)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            message, fds = b"", []
        if not message and not fds:  # the parent is gone
            loop.remove_reader(channel.fileno())
            stop.set()
            return
        for fd in fds:
            sock = socket.socket(fileno=fd)
            sock.setblocking(False)
            loop.create_task(serve(sock))

    loop.add_reader(channel.fileno(), readable)
    try:
        await stop.wait()
    finally:
        with contextlib.suppress(Exception):
            loop.remove_reader(channel.fileno())
