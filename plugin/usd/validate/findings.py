"""A validation finding: what one check found wrong, how bad it is, and on which prim."""

from __future__ import annotations

from dataclasses import asdict, dataclass

SEVERITIES = ("error", "warning", "info")


@dataclass(frozen=True)
class Finding:
    """One problem on one prim (or the stage). ``code`` names the kind of problem."""

    severity: str  # error, warning or info
    code: str
    path: str
    message: str
    validator: str = ""

    @property
    def is_error(self) -> bool:
        return self.severity == "error"

    def to_dict(self) -> dict:
        return asdict(self)

    def line(self) -> str:
        """``error: /Head/Face: message [validator.code]``"""
        tag = f"{self.validator}.{self.code}" if self.validator else self.code
        return f"{self.severity}: {self.path}: {self.message} [{tag}]"


def error(code: str, prim_or_path, message: str) -> Finding:
    return Finding("error", code, _path(prim_or_path), message)


def warning(code: str, prim_or_path, message: str) -> Finding:
    return Finding("warning", code, _path(prim_or_path), message)


def _path(prim_or_path) -> str:
    return str(prim_or_path.GetPath()) if hasattr(prim_or_path, "GetPath") else str(prim_or_path)


def listed(items, limit: int = 6) -> str:
    """A short comma list: the first ``limit`` items and how many more."""
    items = [str(i) for i in items]
    head = ", ".join(items[:limit])
    return head + (f" and {len(items) - limit} more" if len(items) > limit else "")
