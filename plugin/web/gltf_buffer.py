"""A glTF 2.0 document under construction: one binary buffer, its views and accessors, and the GLB file."""

from __future__ import annotations

import json
import struct

import numpy as np

__all__ = ["GltfDocument", "ARRAY_BUFFER", "ELEMENT_ARRAY_BUFFER"]

ARRAY_BUFFER = 34962
ELEMENT_ARRAY_BUFFER = 34963

_COMPONENT = {np.dtype(np.int8): 5120, np.dtype(np.uint8): 5121, np.dtype(np.int16): 5122,
              np.dtype(np.uint16): 5123, np.dtype(np.uint32): 5125, np.dtype(np.float32): 5126}
_TYPE = {1: "SCALAR", 2: "VEC2", 3: "VEC3", 4: "VEC4", 16: "MAT4"}


def _pad(data: bytes, fill: bytes = b"\0", align: int = 4) -> bytes:
    return data + fill * (-len(data) % align)


class GltfDocument:
    """The JSON of a glTF asset and the bytes of its single buffer, written as GLB."""

    def __init__(self, generator: str):
        self.json: dict = {"asset": {"version": "2.0", "generator": generator},
                           "scene": 0, "scenes": [{"nodes": []}], "nodes": [], "meshes": [],
                           "buffers": [{"byteLength": 0}], "bufferViews": [], "accessors": []}
        self._chunks: list[bytes] = []
        self._length = 0

    def add(self, key: str, item: dict) -> int:
        """Append ``item`` to the top-level array ``key``; its index."""
        items = self.json.setdefault(key, [])
        items.append(item)
        return len(items) - 1

    def view(self, data: bytes, target: int | None = None, stride: int | None = None) -> int:
        """A bufferView over ``data`` appended to the buffer, 4-byte aligned."""
        offset = self._length
        self._chunks.append(_pad(data))
        self._length += len(self._chunks[-1])
        view = {"buffer": 0, "byteOffset": offset, "byteLength": len(data)}
        if target is not None:
            view["target"] = target
        if stride is not None:
            view["byteStride"] = stride
        return self.add("bufferViews", view)

    def accessor(self, values: np.ndarray, target: int | None = None, *, bounds: bool = False,
                 normalized: bool = False) -> int:
        """An accessor over ``values`` ((count,) or (count, n)) in a view of its own."""
        values = np.ascontiguousarray(values)
        width = 1 if values.ndim == 1 else int(np.prod(values.shape[1:]))
        item = {"bufferView": self.view(values.tobytes(), target),
                "componentType": _COMPONENT[values.dtype], "count": int(values.shape[0]),
                "type": _TYPE[width]}
        if normalized:
            item["normalized"] = True
        if bounds:
            flat = values.reshape(len(values), width)
            item["min"] = [float(v) for v in flat.min(axis=0)]
            item["max"] = [float(v) for v in flat.max(axis=0)]
        return self.add("accessors", item)

    def sparse_accessor(self, count: int, indices: np.ndarray, values: np.ndarray) -> int:
        """A float VEC3 accessor of ``count`` zeros but ``values`` at ``indices`` (increasing).

        Morph targets touch a few vertices of a mesh; sparse storage keeps the file small.
        """
        values = np.ascontiguousarray(values, dtype=np.float32).reshape(-1, 3)
        indices = np.ascontiguousarray(indices, dtype=np.uint32)
        if not len(indices):  # glTF's sparse count is at least 1: one explicit zero
            indices, values = np.zeros(1, np.uint32), np.zeros((1, 3), np.float32)
        low, high = values.min(axis=0), values.max(axis=0)
        if len(indices) < count:  # the zeros elsewhere count toward the bounds
            low, high = np.minimum(low, 0.0), np.maximum(high, 0.0)
        item = {"componentType": 5126, "count": int(count), "type": "VEC3",
                "min": [float(v) for v in low], "max": [float(v) for v in high],
                "sparse": {"count": int(len(indices)),
                           "indices": {"bufferView": self.view(indices.tobytes()),
                                       "componentType": 5125},
                           "values": {"bufferView": self.view(values.tobytes())}}}
        return self.add("accessors", item)

    def glb(self) -> bytes:
        """The document as one GLB: the JSON chunk, then the binary chunk."""
        binary = b"".join(self._chunks)
        self.json["buffers"][0]["byteLength"] = len(binary)
        text = _pad(json.dumps(self.json, separators=(",", ":")).encode(), b" ")
        total = 12 + 8 + len(text) + 8 + len(binary)
        return b"".join([struct.pack("<4sII", b"glTF", 2, total),
                         struct.pack("<II", len(text), 0x4E4F534A), text,
                         struct.pack("<II", len(binary), 0x004E4942), binary])
