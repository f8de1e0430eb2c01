"""USD's own warnings and errors held back (Tf.DiagnosticTrap), to fold into one line or show under --debug."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from dataclasses import dataclass, field

from .open_stage import tf_reason


@dataclass
class Diagnostics:
    """What USD reported while a block ran: commentary only, source locations dropped."""

    warnings: list[str] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)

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
    """Trap USD diagnostics posted on this thread; dropped after the block unless ``show``."""
    try:
        from pxr import Tf
    except ImportError:  # pragma: no cover - pxr is a dependency
        yield Diagnostics()
        return
    found = Diagnostics()
    with Tf.DiagnosticTrap() as trap:
        try:
            yield found
        finally:
            found.warnings = [d.commentary for d in trap.GetWarnings()]
            found.errors = [d.commentary for d in trap.GetErrors()]
            if not show:
                trap.Clear()


__all__ = ["Diagnostics", "held_diagnostics"]
