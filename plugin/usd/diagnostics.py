"""USD's own warnings and errors held back (Tf.DiagnosticTrap), to fold into one line or show under --debug."""

from __future__ import annotations

import contextlib
import errno
import os
import threading
from collections.abc import Iterator
from dataclasses import dataclass, field

from ..errors import StageError, describe_os_error
from .open_stage import tf_reason


@dataclass
class Diagnostics:
    """What USD reported while a block ran: commentary only, source locations dropped."""

    warnings: list[str] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)
    trap: object = None  # the live Tf.DiagnosticTrap while the block runs

    def said(self) -> str:
        """What USD has reported so far (errors first), as one text."""
        if self.trap is None:
            return "; ".join(self.errors + self.warnings)
        found = [d.commentary for d in self.trap.GetErrors()]
        return "; ".join(found + [d.commentary for d in self.trap.GetWarnings()])

    def summary(self) -> str | None:
        """One line for the user, or None when USD said nothing."""
        said = self.errors or self.warnings
        if not said:
            return None
        kind = "errors" if self.errors else "warnings"
        count = len(said)
        noun = kind if count != 1 else kind[:-1]
        return f"USD reported {count} {noun}, the first: {tf_reason(said[0])}"


@contextlib.contextmanager
def held_diagnostics(show: bool = False) -> Iterator[Diagnostics]:
    """Trap USD diagnostics posted on this thread; dropped after the block unless ``show``.

    When USD is not loaded yet the trap is set as pxr's first import on this thread
    finishes (diviseme.usd.pxr_ready), so a command that never reads a stage never loads it.
    """
    found = Diagnostics()
    thread = threading.get_ident()
    traps: list = []

    def start():
        if threading.get_ident() != thread:
            return  # a trap holds one thread's diagnostics; another thread's are its own
        try:
            from pxr import Tf
        except ImportError:  # pragma: no cover - pxr is a dependency
            return
        holder = Tf.DiagnosticTrap()
        found.trap = holder.__enter__()
        traps.append((holder, found.trap))

    from .pxr_ready import forget, when_ready

    if not when_ready(start):
        start()
    try:
        yield found
    finally:
        forget(start)
        if traps:
            holder, trap = traps[0]
            found.warnings = [d.commentary for d in trap.GetWarnings()]
            found.errors = [d.commentary for d in trap.GetErrors()]
            found.trap = None
            if not show:
                trap.Clear()
            holder.__exit__(None, None, None)


def write_failure(reason: str, target) -> StageError:
    """A StageError for a layer USD could not write, naming the errno when USD's text has it."""
    for code in (errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EACCES, errno.EISDIR,
                 errno.ENOTDIR, errno.ENAMETOOLONG, errno.ENOENT, errno.EIO):
        if os.strerror(code) in reason:
            return StageError(f"USD could not write the layer: "
                              f"{describe_os_error(OSError(code, os.strerror(code)))}", str(target))
    return StageError(f"USD could not write the layer: {tf_reason(reason)}", str(target))


__all__ = ["Diagnostics", "held_diagnostics", "write_failure"]
