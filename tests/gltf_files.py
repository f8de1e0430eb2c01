"""Reading back the GLB files diviseme web writes: accessors (sparse too), nodes, skinning."""

from __future__ import annotations

import json
import struct
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

_DTYPE = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32,
          5126: np.float32}
_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}


class Glb:
    """A GLB's JSON and binary chunk, with accessors decoded to numpy."""

    def __init__(self, data: bytes):
        magic, version, total = struct.unpack_from("<4sII", data, 0)
        assert magic == b"glTF" and version == 2 and total == len(data)
        length, kind = struct.unpack_from("<II", data, 12)
        assert kind == 0x4E4F534A
        self.json = json.loads(data[20:20 + length])
        at = 20 + length
        blength, bkind = struct.unpack_from("<II", data, at)
        assert bkind == 0x004E4942
        self.bin = data[at + 8:at + 8 + blength]

    @classmethod
    def read(cls, path: Path) -> Glb:
        return cls(Path(path).read_bytes())

    def _view(self, index: int, dtype, count: int, width: int, offset: int = 0) -> np.ndarray:
        view = self.json["bufferViews"][index]
        start = view.get("byteOffset", 0) + offset
        return np.frombuffer(self.bin, dtype=dtype, count=count * width, offset=start).reshape(count, width)

    def accessor(self, index: int) -> np.ndarray:
        a = self.json["accessors"][index]
        dtype, width = _DTYPE[a["componentType"]], _WIDTH[a["type"]]
        if "bufferView" in a:
            values = self._view(a["bufferView"], dtype, a["count"], width, a.get("byteOffset", 0)).copy()
        else:
            values = np.zeros((a["count"], width), dtype=dtype)
        if "sparse" in a:
            s = a["sparse"]
            idx = self._view(s["indices"]["bufferView"], _DTYPE[s["indices"]["componentType"]],
                             s["count"], 1).reshape(-1)
            values[idx] = self._view(s["values"]["bufferView"], dtype, s["count"], width)
        return values if width > 1 else values.reshape(-1)

    def node_named(self, name: str) -> int:
        return next(i for i, n in enumerate(self.json["nodes"]) if n.get("name") == name and "mesh" in n)

    def mesh_of(self, name: str) -> dict:
        return self.json["meshes"][self.json["nodes"][self.node_named(name)]["mesh"]]

    def channel(self, node: int, path: str) -> tuple[np.ndarray, np.ndarray]:
        """(times, values) of the animation channel on ``node``'s ``path``."""
        anim = self.json["animations"][0]
        for c in anim["channels"]:
            if c["target"] == {"node": node, "path": path}:
                sampler = anim["samplers"][c["sampler"]]
                return self.accessor(sampler["input"]), self.accessor(sampler["output"])
        raise KeyError((node, path))


def _matrix(t, r, s) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = Rotation.from_quat(r).as_matrix() * np.asarray(s)[None, :]
    m[:3, 3] = t
    return m


def posed_positions(glb: Glb, mesh_name: str, key: int) -> np.ndarray:
    """The mesh's vertices as a glTF viewer poses them at animation key ``key`` (STEP)."""
    nodes = glb.json["nodes"]
    node = glb.node_named(mesh_name)
    mesh = glb.json["meshes"][nodes[node]["mesh"]]
    prim = mesh["primitives"][0]
    points = glb.accessor(prim["attributes"]["POSITION"]).astype(np.float64)
    if "targets" in prim:
        _, weights = glb.channel(node, "weights")
        w = weights.reshape(-1, len(prim["targets"]))[key]
        for k, target in enumerate(prim["targets"]):
            points = points + w[k] * glb.accessor(target["POSITION"])
    if "skin" not in nodes[node]:
        return points
    parent = {c: i for i, n in enumerate(nodes) for c in n.get("children", [])}

    def local(i: int) -> np.ndarray:
        n = nodes[i]
        trs = [n.get("translation", [0, 0, 0]), n.get("rotation", [0, 0, 0, 1]), n.get("scale", [1, 1, 1])]
        for k, path in enumerate(("translation", "rotation", "scale")):
            try:
                trs[k] = glb.channel(i, path)[1][key]
            except KeyError:
                pass
        return _matrix(*trs)

    def world(i: int) -> np.ndarray:
        return world(parent[i]) @ local(i) if i in parent else local(i)

    skin = glb.json["skins"][nodes[node]["skin"]]
    ibm = glb.accessor(skin["inverseBindMatrices"]).reshape(-1, 4, 4).transpose(0, 2, 1)
    joint_m = np.array([world(j) @ ibm[k] for k, j in enumerate(skin["joints"])])
    joints = glb.accessor(prim["attributes"]["JOINTS_0"]).astype(np.int64)
    weights = glb.accessor(prim["attributes"]["WEIGHTS_0"]).astype(np.float64)
    blend = np.einsum("vk,vkij->vij", weights, joint_m[joints])
    return np.einsum("vij,vj->vi", blend[:, :3, :3], points) + blend[:, :3, 3]
