"""The WebSocket server of `diviseme serve`: one protocol Session per client, on asyncio.

Each WebSocket text message is one client message of diviseme.StreamProtocol.1; the
answers go back one server message a WebSocket message, as soon as they are made. A bad
message gets an error naming its field and the connection goes on; a client that goes away
mid-utterance takes its session with it. Handshakes pass admission.Admission (origin,
token, the cap on clients). What one client can make the server hold is bounded: a
message is at most MAX_MESSAGE bytes and MAX_QUEUE of them wait to be read, the session's
limits (protocol.py) bound its phones, and a line's answers wait at most OUTBOX messages
for a client that does not read them: its synthesis pauses until it reads.
"""

from __future__ import annotations

import asyncio
import contextlib
import functools
import http
import json
import os
import socket
import threading
import time
from collections import deque
from collections.abc import Callable

from ..errors import DivisemeError
from ..speech import espeak
from .admission import Admission
from .protocol import MAX_MESSAGE, Session

__all__ = ["MAX_MESSAGE", "OUTBOX", "StreamServer", "serve_forever", "serve_workers"]

#: client messages that may wait to be read, per client (then its socket stops being read)
MAX_QUEUE = 4
#: a line's answers that may wait for a client to read them (about 0.6 MB of audio and
#: frames at most): then its synthesis waits
OUTBOX = 64
#: a turn at making a line's answers: at most this many messages or seconds, then the
#: next client waiting for a turn has one (round robin)
TURN_MESSAGES = 16
TURN_S = 0.01
#: seconds a client may leave its line's messages unread before the line is stopped (its
#: copy of eSpeak NG goes back to the others; the client gets an error when it reads again)
STALL_S = 30.0

#: seconds a phone may run ahead of the wall clock (``--max-ahead``)
MAX_AHEAD_S = 5.0
#: the line each server speaks to itself before it listens
WARM_UP = {"type": "text", "text": "Thank you, that will be all."}


_DONE = object()  # the end of a relayed answer


class _Failed:
    def __init__(self, exc: BaseException):
        self.exc = exc


class _Turns:
    """Turns at making answers, taken in the order they were asked for: the lines of all
    clients advance a bounded piece each in turn, so a long line never holds up a short one
    for more than one turn per line ahead of it."""

    def __init__(self):
        self._lock = threading.Lock()
        self._waiting: deque[threading.Event] = deque()
        self._busy = False

    @contextlib.contextmanager
    def turn(self):
        mine = threading.Event()
        with self._lock:
            if self._busy:
                self._waiting.append(mine)
            else:
                self._busy = True
                mine.set()
        mine.wait()
        try:
            yield
        finally:
            with self._lock:
                if self._waiting:
                    self._waiting.popleft().set()  # the turn passes straight on
                else:
                    self._busy = False


@functools.cache
def _malloc_trim():
    import ctypes
    import ctypes.util

    try:
        return ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6").malloc_trim
    except (OSError, AttributeError):  # not glibc: nothing to hand back this way
        return None


def _give_back_memory() -> None:
    """Hand the heap's free pages back to the system (glibc keeps them, in the arena of
    each thread that spoke a line, for reuse): once the last client has gone, the server's
    memory is back to what it was before they came."""
    trim = _malloc_trim()
    if trim is not None:
        trim(0)


def _dumps(message: dict) -> str:
    return json.dumps(message, separators=(",", ":"))


class StreamServer:
    """Serves clients on ``host``:``port`` (0: a free port, read back from ``port``)."""

    def __init__(self, settings=None, host: str = "127.0.0.1", port: int = 8765, *,
                 max_ahead_s: float | None = MAX_AHEAD_S, living_head: bool = True,
                 log: Callable[[str], None] | None = None, admission: Admission | None = None):
        self.settings, self.host, self.port = settings, host, port
        #: serve_workers: (channel, closed counts, this worker's index); the connections
        #: come from the parent over the channel instead of a socket of this server's own
        self.handoff: tuple | None = None
        self.admission = admission or Admission()
        self._turns = _Turns()
        self._stalled_lines = 0  # lines stopped for a client that did not read them
        self.parent: int | None = None  # serve_workers: the pid whose end stops this worker
        self.max_ahead_s, self.living_head = max_ahead_s, living_head
        self.log = log or (lambda _m: None)
        self.clients = 0
        self._server = None
        self._thread: threading.Thread | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._stop: asyncio.Event | None = None

    async def _handler(self, ws) -> None:
        from websockets.exceptions import ConnectionClosed

        session = Session(self.settings, living_head=self.living_head,
                          max_ahead_s=self.max_ahead_s)
        self.clients += 1
        peer = getattr(ws, "remote_address", None)
        try:
            await ws.send(_dumps(session.ready()))
            async for raw in ws:
                if isinstance(raw, bytes):  # a chunk of live audio (after listen)
                    answers = session.pcm(raw)
                elif '"text"' in raw or "\\u" in raw:  # may speak a line ("te\u0078t" too)
                    await self._relay(ws, session, raw)
                    continue
                else:
                    answers = session.handle(raw)
                for message in answers:
                    await ws.send(_dumps(message))
        except ConnectionClosed:
            pass
        finally:
            self.clients -= 1
            if session.open:
                self.log(f"client {peer} left mid-utterance; its phones are dropped")
            if self.clients == 0:
                _give_back_memory()

    async def _relay(self, ws, session: Session, raw: str) -> None:
        """Answer a message that may speak a line: the session runs on a thread of its own
        (so other clients go on) and each message it makes is sent as soon as it is made, so
        a long line's first audio reaches the client while eSpeak NG is still speaking it.

        The thread makes the answers in turns (``_Turns``: TURN_MESSAGES or TURN_S at a
        time, round robin over the lines being spoken), and at most OUTBOX of them wait
        here to be sent: a client that does not read pauses its own synthesis (each line
        has its own copy of eSpeak NG) and no one else's. If the client goes, the thread
        stops the synthesis.
        """
        loop = asyncio.get_running_loop()
        queue: asyncio.Queue = asyncio.Queue()
        room = threading.Semaphore(OUTBOX)
        stop = threading.Event()
        turns = self._turns

        def hand(item) -> None:
            try:
                loop.call_soon_threadsafe(queue.put_nowait, item)
            except RuntimeError:  # pragma: no cover - the loop closed: the server stops
                stop.set()

        def produce() -> None:
            answers = session.answers(raw)
            try:
                # the first message outside any turn: it may wait for a copy of eSpeak NG
                # (MAX_SYNTHESES busy), which must not hold up the lines already speaking
                first = next(answers, _DONE)
                done = first is _DONE
                pending = [] if done else [first]
                while pending or (not done and not stop.is_set()):
                    batch, pending = pending, []
                    with turns.turn():
                        until = time.perf_counter() + TURN_S
                        while not done and len(batch) < TURN_MESSAGES and \
                                time.perf_counter() < until:
                            message = next(answers, _DONE)
                            if message is _DONE:
                                done = True
                                break
                            batch.append(message)
                    for message in batch:
                        while not room.acquire(timeout=0.1):  # the client reads, or goes
                            if stop.is_set():
                                return
                        hand(_dumps(message))
            except BaseException as exc:  # pragma: no cover - a defect: raised in the handler
                hand(_Failed(exc))
            finally:
                answers.close()
                hand(_DONE)

        worker = threading.Thread(target=produce, name="diviseme-line", daemon=True)
        worker.start()
        stalled = False
        try:
            while True:
                item = await queue.get()
                if item is _DONE:
                    break
                if isinstance(item, _Failed):  # pragma: no cover
                    raise item.exc
                sending = asyncio.ensure_future(ws.send(item))
                done, _ = await asyncio.wait({sending}, timeout=STALL_S)
                if not done:  # the client reads nothing: stop the line, keep the session
                    stalled = True
                    stop.set()
                    self._stalled_lines += 1
                await sending
                room.release()
                if stalled:
                    break
        finally:
            stop.set()
            while worker.is_alive():  # waits without holding up the loop
                await asyncio.sleep(0.01)
        if stalled:
            session.drop()
            await ws.send(_dumps({"type": "error", "field": "text", "message":
                                  f"the line was stopped: its messages were not read for "
                                  f"{STALL_S:g} s, and a line holds a copy of eSpeak NG while "
                                  "it waits; read as it is spoken"}))
            await ws.send(_dumps(session.ready()))

    def _admit(self, connection, request):
        """process_request: refuse a handshake that admission does not let in, with the
        reason as the body of its HTTP answer (403 origin, 401 token, 503 full)."""
        from websockets.datastructures import MultipleValuesError

        admission = self.admission
        try:
            origin = request.headers.get("Origin")
            authorization = request.headers.get("Authorization")
        except MultipleValuesError:
            return self._refuse(connection, http.HTTPStatus.BAD_REQUEST,
                                "more than one Origin or Authorization header")
        reason = admission.origin_refusal(origin)
        if reason is not None:
            return self._refuse(connection, http.HTTPStatus.FORBIDDEN, reason)
        reason = admission.token_refusal(authorization, request.path)
        if reason is not None:
            return self._refuse(connection, http.HTTPStatus.UNAUTHORIZED, reason)
        if not admission.enter():
            return self._refuse(connection, http.HTTPStatus.SERVICE_UNAVAILABLE,
                                f"the server is full: {admission.max_clients} clients at once "
                                "(--max-clients); try again later")
        connection.connection_lost_waiter.add_done_callback(lambda _done: admission.leave())
        return None

    def _refuse(self, connection, status: http.HTTPStatus, reason: str):
        peer = getattr(connection, "remote_address", None)
        self.log(f"refused a connection from {peer}: {reason}")
        return connection.respond(status, f"diviseme serve: {reason}\n")

    def warm_up(self) -> int:
        """Speak one short line through a session before the first client comes, so no
        client waits on what the first line loads (modules, tables, eSpeak NG and its
        dictionary, and its second copy that reads words' stress); then freeze the heap,
        so the collector's full passes stay short.
        Returns the number of frames the line made."""
        import gc

        answers = Session(self.settings, living_head=self.living_head).handle(WARM_UP)
        with contextlib.suppress(DivisemeError):  # the stress of words given without it
            espeak.phonemes(WARM_UP["text"])
        gc.collect()
        gc.freeze()
        _give_back_memory()  # and the idle server is as small as it will be between clients
        return sum(1 for m in answers if m["type"] == "frame")

    async def run(self, ready: Callable[[int], None] | None = None) -> None:
        """Serve until ``stop``; ``ready`` is called with the port once listening."""
        self.warm_up()
        self._loop = asyncio.get_running_loop()
        self._stop = asyncio.Event()
        with contextlib.ExitStack() as stack:
            # handed connections: the server listens only on a Unix socket whose name is
            # gone, which no client can reach; the parent's connections are served with
            # its protocol factory
            where = ({"sock": stack.enter_context(_private_unix_socket())} if self.handoff
                     else {"host": self.host, "port": self.port})
            await self._serve(ready, where)

    async def _serve(self, ready, where: dict) -> None:
        from websockets.asyncio.server import serve

        async with serve(self._handler, max_size=MAX_MESSAGE, max_queue=MAX_QUEUE,
                         compression=None, process_request=self._admit, **where) as server:
            self._server = server
            tasks = []
            if self.handoff:
                from .handoff import serve_handed

                channel, closed, index = self.handoff
                tasks.append(asyncio.ensure_future(serve_handed(
                    channel, server.server._protocol_factory, closed, index, self._stop)))
            else:
                self.port = server.sockets[0].getsockname()[1]
            if ready:
                ready(self.port)
            if self.parent is not None:
                tasks.append(asyncio.ensure_future(self._watch_parent()))
            await self._stop.wait()
            for task in tasks:
                task.cancel()

    async def _watch_parent(self) -> None:
        while os.getppid() == self.parent:
            await asyncio.sleep(1.0)
        self._stop.set()

    def stop(self) -> None:
        if self._loop is not None and self._stop is not None:
            self._loop.call_soon_threadsafe(self._stop.set)
        if self._thread is not None:
            self._thread.join(timeout=10)

    def start(self) -> int:
        """Serve from a background thread (tests, benchmarks); returns the port."""
        started = threading.Event()
        failure: list[BaseException] = []

        def main():
            try:
                asyncio.run(self.run(lambda _port: started.set()))
            except BaseException as exc:  # pragma: no cover - reported to start()
                failure.append(exc)
                started.set()

        self._thread = threading.Thread(target=main, name="diviseme-serve", daemon=True)
        self._thread.start()
        started.wait(timeout=30)
        if failure:
            raise failure[0]
        return self.port


@contextlib.contextmanager
def _private_unix_socket():
    """A listening Unix socket no one can connect to: bound in a new folder of this user's
    alone, then its name and the folder removed (it goes on listening, unreachable)."""
    import tempfile

    folder = tempfile.mkdtemp(prefix="diviseme-serve-")
    path = os.path.join(folder, "worker")
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        sock.bind(path)
        sock.listen(1)
    except OSError:
        sock.close()
        raise
    finally:
        with contextlib.suppress(OSError):
            os.unlink(path)
        with contextlib.suppress(OSError):
            os.rmdir(folder)
    with sock:
        yield sock


def serve_forever(server: StreamServer, ready: Callable[[int], None] | None = None) -> None:
    """Run ``server`` in this thread until interrupted."""
    asyncio.run(server.run(ready))


def serve_workers(make: Callable[[int], StreamServer], host: str, port: int, workers: int,
                  ready: Callable[[int], None] | None = None) -> None:
    """Serve from ``workers`` processes, until interrupted: this process listens on the port
    and hands each connection to the worker with the fewest open (stream/handoff.py), a
    client staying with its worker. ``make(port)`` builds each process's server."""
    import multiprocessing
    import signal

    from .handoff import Dispatcher

    listener = socket.create_server(
        (host, port), family=socket.AF_INET6 if ":" in host else socket.AF_INET, backlog=512)
    port = listener.getsockname()[1]
    context = multiprocessing.get_context("fork")
    up = context.Event()
    count = context.Value("i", 0)
    closed = context.Array("i", workers)  # each worker's connections that have closed
    pairs = [socket.socketpair(socket.AF_UNIX, socket.SOCK_STREAM) for _ in range(workers)]

    parent = os.getpid()
    clients = context.Value("i", 0)  # --max-clients counts the clients of every worker

    def worker(index: int):
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        listener.close()
        for i, (ours, theirs) in enumerate(pairs):
            ours.close()
            if i != index:
                theirs.close()
        server = make(port)
        server.parent = parent  # the worker stops when the process that started it is gone
        server.handoff = (pairs[index][1], closed, index)
        server.admission.count = clients

        def listening(_port):
            with count.get_lock():
                count.value += 1
                if count.value == workers:
                    up.set()

        serve_forever(server, listening)

    procs = [context.Process(target=worker, args=(i,), name=f"diviseme-serve-{i}",
                             daemon=True) for i in range(workers)]
    for proc in procs:
        proc.start()
    for _ours, theirs in pairs:
        theirs.close()

    try:  # a signal (diviseme.interrupts, installed by the command) ends the loop: finally
        # stops the workers
        up.wait(timeout=60)
        if ready:
            ready(port)
        dispatcher = Dispatcher(listener, [ours for ours, _ in pairs], closed,
                                lambda i: procs[i].is_alive())
        dispatcher.run(lambda: any(proc.is_alive() for proc in procs))
    finally:
        listener.close()
        for ours, _theirs in pairs:
            ours.close()
        for proc in procs:
            if proc.is_alive():
                proc.terminate()
        for proc in procs:
            proc.join(timeout=10)
