"""Checking a stage's layer files before USD reads them: regular files, nesting within bounds.

USD parses and converts nested values by recursion, so a layer that nests dictionaries
(or prims) tens of thousands deep overflows a thread's stack: USD's text parser crashes
at about 100,000 levels, the conversion of layer metadata to Python and USD's own
validators at 13,000-20,000. A FIFO, device or socket named as a layer blocks the reader
forever. Every layer a stage would compose (the root, its sublayers, references and
payloads, found with Sdf before the stage is composed) is checked first: a text layer's
bracket depth is counted from its bytes before USD parses it, a crate layer's dictionary
values are measured on a thread with a stack large enough for any depth USD could read.
"""

from __future__ import annotations

import threading
from pathlib import Path

import numpy as np

from ..errors import StageError
from ..input_files import refuse_special

#: The deepest nesting of brackets (prims, dictionaries, metadata, arrays) or of dictionary
#: values accepted in a layer; real layers stay under 20, USD's recursion fails past 13,000.
MAX_NESTING = 1000
#: Bytes of a text layer counted at a time (bounds the memory the count needs: about 8 bytes
#: a byte of chunk for the index arrays, so 1 MiB keeps a 9 MB head under 10 MiB).
_CHUNK = 1 << 20
#: The stack of the thread that converts a crate layer's dictionaries (address space only).
_STACK = 512 * 1024 * 1024
_STEP = np.zeros(256, dtype=np.int8)
_STEP[list(b"([{")] = 1
_STEP[list(b")]}")] = -1
#: Sdf fields that hold dictionaries.
_DICT_FIELDS = ("customLayerData", "customData", "assetInfo", "clips", "expressionVariables")

__all__ = ["MAX_NESTING", "check_layer_files", "text_nesting"]


def text_nesting(path: Path) -> tuple[int, int]:
    """(deepest bracket nesting, byte offset where it is reached) of a text file.

    Strings are not told apart from the structure: closing brackets inside a string can
    only lower the count, so the depth is measured as the rise above the lowest level
    seen so far, which a string of closers cannot hide.
    """
    depth, lowest, best, at, offset = 0, 0, 0, 0, 0
    with open(path, "rb") as f:
        while chunk := f.read(_CHUNK):
            steps = _STEP[np.frombuffer(chunk, dtype=np.uint8)]
            where = np.flatnonzero(steps)
            if where.size:
                level = depth + np.cumsum(steps[where], dtype=np.int64)
                floor = np.minimum(np.minimum.accumulate(level), lowest)
                rise = level - floor
                top = int(np.argmax(rise))
                if rise[top] > best:
                    best, at = int(rise[top]), offset + int(where[top])
                depth, lowest = int(level[-1]), int(floor[-1])
            offset += len(chunk)
    return best, at


def _line_of(path: Path, offset: int) -> int:
    line = 1
    with open(path, "rb") as f:
        done = 0
        while done < offset and (chunk := f.read(min(_CHUNK, offset - done))):
            line += chunk.count(b"\n")
            done += len(chunk)
    return line


def _is_text_layer(path: Path) -> bool:
    with open(path, "rb") as f:
        return f.read(5) == b"#usda"


def _dict_depth(value) -> int:
    """Nesting of a Python dict, counted without recursion."""
    deepest, todo = 0, [(value, 1)]
    while todo:
        item, level = todo.pop()
        if isinstance(item, dict):
            deepest = max(deepest, level)
            todo.extend((v, level + 1) for v in item.values())
    return deepest


def _crate_dicts(layer) -> tuple[int, str]:
    """(deepest dictionary nesting, where) over the dictionary fields of every spec of ``layer``."""
    found: list = [0, ""]

    def visit(path):
        spec = layer.GetObjectAtPath(path)
        for field in _DICT_FIELDS:
            if spec is not None and spec.HasInfo(field):
                depth = _dict_depth(spec.GetInfo(field))
                if depth > found[0]:
                    found[:] = [depth, f"<{path}> {field}"]

    def walk():
        try:
            layer.Traverse(layer.pseudoRoot.path, visit)
        except Exception:  # noqa: BLE001  a field USD cannot read is the stage open's to report
            pass

    old = threading.stack_size()
    threading.stack_size(_STACK)
    try:
        worker = threading.Thread(target=walk, name="diviseme-layer-guard")
        worker.start()
    finally:
        threading.stack_size(old)
    worker.join()
    return found[0], found[1]


def _check_one(path: Path):
    """The opened Sdf layer at ``path`` once it is known to be safe to read, else StageError."""
    from pxr import Sdf, Tf

    where = str(path)
    refuse_special(path, StageError)
    if _is_text_layer(path):
        depth, offset = text_nesting(path)
        if depth > MAX_NESTING:
            raise StageError(f"line {_line_of(path, offset)}: brackets (prims, dictionaries or "
                             f"values) nest more than {MAX_NESTING} deep ({depth}); USD's reader "
                             "would overflow its stack on it, so it is not opened", where)
    try:
        layer = Sdf.Layer.FindOrOpen(where)
    except Tf.ErrorException:
        return None  # the stage's own open names USD's reason
    if layer is None:
        return None
    if not _is_text_layer(path) and path.suffix.lower() != ".usdz":
        depth, site = _crate_dicts(layer)
        if depth > MAX_NESTING:
            raise StageError(f"{site} nests dictionaries {depth} deep, more than {MAX_NESTING}; "
                             "USD's validators and its conversion to Python would overflow "
                             "their stack on it, so it is not used", where)
    return layer


def _dependencies(layer) -> list[Path]:
    """Files of the sublayers, references and payloads ``layer`` names that resolve to a path."""
    from pxr import Ar, Sdf

    out = []
    resolver = Ar.GetResolver()
    for asset in layer.GetCompositionAssetDependencies():
        if not asset:
            continue
        resolved = str(resolver.Resolve(Sdf.ComputeAssetPathRelativeToLayer(layer, asset)))
        if resolved and "[" not in resolved:  # a file inside a package is the package's
            out.append(Path(resolved))
    return out


def check_layer_files(path: str | Path) -> list:
    """Check ``path`` and every layer file it composes; the Sdf layers opened (keep them)."""
    todo, seen, layers = [Path(path)], set(), []
    while todo:
        current = todo.pop()
        key = str(current.resolve()) if current.exists() else str(current)
        if key in seen:
            continue
        seen.add(key)
        if not current.exists():
            continue  # USD reports a missing layer as a composition error
        layer = _check_one(current)
        if layer is None:
            continue
        layers.append(layer)
        if current.suffix.lower() != ".usdz":
            todo.extend(_dependencies(layer))
    return layers
