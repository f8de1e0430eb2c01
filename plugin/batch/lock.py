"""The OUTDIR lock: one batch (or one shard of it) at a time, its holder named, stale locks taken over."""

from __future__ import annotations

import contextlib
import datetime as dt
import json
import os
import socket
from collections.abc import Iterator
from pathlib import Path

from ..errors import DivisemeError, SystemFailure, describe_os_error

LOCK_SCHEMA = "diviseme.BatchLock.1"
#: the lock of a whole run; a shard's is ``.batch.shard-I-of-K.lock``
WHOLE = ".batch.lock"


def lock_name(shard: tuple[int, int] | None) -> str:
    return WHOLE if shard is None else f".batch.shard-{shard[0]}-of-{shard[1]}.lock"


def _holder(path: Path) -> dict | None:
    """The lock's contents, or None when it is gone or unreadable (a half-written lock)."""
    try:
        with open(path, "rb", opener=lambda p, f: os.open(p, f | os.O_NOFOLLOW)) as f:
            data = json.loads(f.read(4096).decode("utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def _alive(holder: dict) -> bool:
    """Whether the holder may still run: always when it ran on another host (cannot be checked)."""
    if holder.get("host") != socket.gethostname():
        return True
    pid = holder.get("pid")
    if not isinstance(pid, int) or pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _describe(holder: dict) -> str:
    return (f"process {holder.get('pid')} on {holder.get('host')} since {holder.get('started')}")


def _take(path: Path) -> bool:
    """Create the lock file exclusively, whole; False when it already exists. The lock is
    written beside it first and hard-linked into place, so another run never reads it empty
    (and takes it for a killed run's) between its creation and its contents."""
    doc = {"schema": LOCK_SCHEMA, "pid": os.getpid(), "host": socket.gethostname(),
           "started": dt.datetime.now(dt.UTC).isoformat(timespec="seconds")}
    draft = path.with_name(f"{path.name}.{os.getpid()}.tmp")
    try:
        with open(draft, "w", encoding="utf-8") as f:
            f.write(json.dumps(doc) + "\n")
        os.link(draft, path)
    except FileExistsError:
        return False
    except OSError as exc:  # named by the lock's own path: the folder is what cannot be written
        raise SystemFailure(describe_os_error(exc), str(path)) from None
    finally:
        with contextlib.suppress(OSError):
            os.unlink(draft)
    return True


def _check_free(path: Path, outdir: Path) -> None:
    """Raise when a live run holds ``path``; remove it when its holder is gone."""
    holder = _holder(path)
    if holder is None:
        if path.is_symlink() or path.exists():
            with contextlib.suppress(OSError):
                os.unlink(path)  # unreadable: a run killed while writing it
        return
    if _alive(holder):
        raise DivisemeError(f"another batch is writing this folder: {_describe(holder)} holds "
                            f"{path.name} (wait for it, or remove the lock if that run is gone)",
                            str(outdir))
    with contextlib.suppress(OSError):
        os.unlink(path)  # stale: its process has ended


@contextlib.contextmanager
def outdir_lock(outdir: Path, shard: tuple[int, int] | None = None) -> Iterator[Path]:
    """Hold OUTDIR's lock for the body; a whole run and any shard exclude each other."""
    path = outdir / lock_name(shard)
    for _ in range(3):
        if _take(path):
            break
        _check_free(path, outdir)
    else:
        raise DivisemeError("cannot take the batch lock: another run keeps taking it", str(path))
    try:
        others = [outdir / WHOLE] if shard is not None else sorted(outdir.glob(".batch.shard-*.lock"))
        for other in others:
            _check_free(other, outdir)
        yield path
    finally:
        with contextlib.suppress(OSError):
            os.unlink(path)


__all__ = ["outdir_lock", "lock_name"]
