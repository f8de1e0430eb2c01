"""Makes USD ready for diviseme the moment pxr is first imported: schema and head search path.

``import diviseme`` must not load USD (about 110 MiB and a fifth of a second) for commands
that never touch a stage, yet two things have to happen before any stage is read: the
codeless schema registered (the plug registry reads plugins once) and the bundled head's
folder put on the default resolver's search path (taken only before the resolver is
made). ``install`` does both at once when pxr is already loaded, otherwise it waits on
``sys.meta_path`` for the first ``import pxr`` and does them as that import finishes.
"""

from __future__ import annotations

import os
import sys
import threading
from pathlib import Path

#: The bundled head's identifier: a search-path asset path (no ./ or ../), resolved by USD's
#: default resolver through the folder ``add_search_path`` (and ``diviseme env``) adds.
SAMPLE_HEAD_ID = "diviseme_sample_head.usda"
SEARCH_VARIABLE = "PXR_AR_DEFAULT_SEARCH_PATH"

__all__ = ["SAMPLE_HEAD_ID", "SEARCH_VARIABLE", "sample_head_folder", "add_search_path",
           "install", "ready", "when_ready", "forget"]

_lock = threading.Lock()
_done = False
#: called once with no arguments right after the schema is registered (when_ready)
_waiting: list = []


def sample_head_folder() -> Path | None:
    """The folder holding the bundled head and its search-path identifier, None if absent.

    A checkout (and an editable install) keeps it in ``sample_stages/head``, a wheel in
    ``diviseme/sample_head``; found from this file so ``import diviseme`` stays light.
    """
    package = Path(__file__).resolve().parents[1]
    for folder in (package.parent / "sample_stages" / "head", package / "sample_head"):
        if (folder / SAMPLE_HEAD_ID).is_file():
            return folder
    return None


def add_search_path() -> bool:
    """Put the bundled head's folder on USD's default search path, before any resolve.

    ``Ar.DefaultResolver.SetDefaultSearchPath`` only takes effect before the resolver is
    first made, so the first ``import pxr`` after ``import diviseme`` calls this; other
    hosts get the same folder from ``PXR_AR_DEFAULT_SEARCH_PATH`` (``diviseme env``
    prints the line).
    """
    folder = sample_head_folder()
    if folder is None:
        return False
    try:
        from pxr import Ar
    except ImportError:  # pragma: no cover - usd-core absent
        return False
    current = [p for p in os.environ.get(SEARCH_VARIABLE, "").split(os.pathsep) if p]
    if str(folder) not in current:
        Ar.DefaultResolver.SetDefaultSearchPath([*current, str(folder)])
    return True


def ready() -> None:
    """Register the schema and the search path once (pxr must be importable)."""
    global _done
    with _lock:
        if _done:
            return
        _done = True
    from . import registration

    registration.register()
    add_search_path()
    while _waiting:
        _waiting.pop(0)()


def when_ready(callback) -> bool:
    """Call ``callback()`` as pxr finishes loading; False (and no call) when it is loaded already."""
    with _lock:
        if _done:
            return False
        _waiting.append(callback)
        return True


def forget(callback) -> None:
    """Drop a ``when_ready`` callback that has not run."""
    with _lock:
        if callback in _waiting:
            _waiting.remove(callback)


class _ThenReady:
    """pxr's own loader, followed by ``ready()`` once the package has executed."""

    def __init__(self, inner):
        self._inner = inner

    def create_module(self, spec):
        return self._inner.create_module(spec)

    def exec_module(self, module):
        self._inner.exec_module(module)
        ready()

    def __getattr__(self, name):  # resources and the like: pxr's loader answers
        return getattr(self._inner, name)


class _WatchPxr:
    """Finds nothing itself: hands the first ``import pxr`` a loader that ends in ``ready``."""

    def find_spec(self, name, path=None, target=None):
        if name != "pxr":
            return None
        _unwatch()
        for finder in sys.meta_path:  # the finders after this one, as the import would
            find = getattr(finder, "find_spec", None)
            spec = find(name, path, target) if find is not None else None
            if spec is not None:
                break
        else:
            return None  # usd-core absent: the generator works without USD
        if spec.loader is not None:
            spec.loader = _ThenReady(spec.loader)
        return spec


_watcher = _WatchPxr()


def _unwatch() -> None:
    try:
        sys.meta_path.remove(_watcher)
    except ValueError:
        pass


def install() -> None:
    """Make USD ready now when pxr is loaded, else at its first import."""
    if "pxr" in sys.modules:
        ready()
    elif _watcher not in sys.meta_path:
        sys.meta_path.insert(0, _watcher)
