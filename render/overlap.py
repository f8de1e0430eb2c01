"""Writes frame N's EXR on a worker thread while frame N+1 renders."""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path


class FrameWriter:
    """At most one frame is being written while the next renders; errors surface in order.

    Mitsuba and OpenEXR release the interpreter lock while they work, so the write (ZIP
    compression, the rename) runs beside Dr.Jit's kernels instead of after them. Only one
    write is ever pending, so memory stays at two frames whatever the shot's length, and a
    failed write stops the render at the next frame with that frame's own error.
    """

    def __init__(self):
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="diviseme-exr")
        self._pending: Future | None = None
        self._done: Callable[[Path], None] | None = None

    def submit(self, write: Callable[[], Path], done: Callable[[Path], None]) -> None:
        """Queue ``write`` after the pending one has finished; ``done(path)`` follows it."""
        self.wait()
        self._pending = self._pool.submit(write)
        self._done = done

    def wait(self) -> None:
        """Finish the pending write (raising its error, if any)."""
        if self._pending is None:
            return
        pending, done = self._pending, self._done
        self._pending = self._done = None
        path = pending.result()
        if done is not None:
            done(path)

    def __enter__(self) -> FrameWriter:
        return self

    def __exit__(self, kind, value, tb) -> None:
        try:
            if kind is None:
                self.wait()
            elif self._pending is not None:
                # A frame already rendered is still written whole (each write is atomic);
                # the error in flight is the one to report, not a later one of this write.
                try:
                    self._pending.result()
                except Exception:  # noqa: BLE001
                    pass
        finally:
            self._pool.shutdown(wait=True)
