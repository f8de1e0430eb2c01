"""One USD mesh as a glTF mesh: triangles per bound material, split vertices, skin and morph targets."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pxr import Usd, UsdGeom, UsdShade

from ..errors import StageError
from ..heads.cavity import cavity_parameters, read_cavity
from ..measure.skinning import MeshDeformer, smooth_normals
from .gltf_buffer import ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER, GltfDocument

__all__ = ["MeshGeometry", "read_geometry", "add_mesh", "MAX_INFLUENCES"]

#: three.js (and most real-time viewers) read JOINTS_0/WEIGHTS_0 only
MAX_INFLUENCES = 4


@dataclass
class MeshGeometry:
    """A mesh's glTF vertices (each a USD point with one UV and normal) and triangles."""

    name: str
    points: np.ndarray  # (V, 3) in glTF space
    normals: np.ndarray  # (V, 3)
    uvs: np.ndarray | None  # (V, 2), glTF's top-left origin
    source: np.ndarray  # (V,) the USD point of each vertex
    groups: list[tuple[UsdShade.Material | None, np.ndarray]]  # material, (T, 3) vertex indices
    cavity: np.ndarray | None = None  # (V,) primvars:diviseme:cavity of each vertex's point


def _per_corner(values, interpolation: str, corner_points: np.ndarray,
                corner_faces: np.ndarray, what: str, where: str) -> np.ndarray:
    values = np.asarray(values, dtype=np.float64)
    values = values.reshape(len(values), -1)
    wanted = {"faceVarying": len(corner_points), "vertex": corner_points.max() + 1,
              "varying": corner_points.max() + 1, "uniform": corner_faces.max() + 1,
              "constant": 1}.get(interpolation)
    if wanted is None or len(values) < wanted:
        raise StageError(f"{what} has {len(values)} values for {interpolation!r} interpolation "
                         f"(needs {wanted}); it cannot be exported", where)
    if interpolation == "faceVarying":
        return values[: len(corner_points)]
    if interpolation in ("vertex", "varying"):
        return values[corner_points]
    if interpolation == "uniform":
        return values[corner_faces]
    return np.repeat(values[:1], len(corner_points), axis=0)


def _triangles(counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Fan triangles as corner indices (T, 3) and the face of each triangle."""
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    per_face = np.maximum(counts - 2, 0)
    face = np.repeat(np.arange(len(counts)), per_face)
    step = np.arange(per_face.sum()) - np.repeat(np.cumsum(per_face) - per_face, per_face)
    first = starts[face]
    return np.stack([first, first + step + 1, first + step + 2], axis=1), face


def _material_groups(prim: Usd.Prim, tri_faces: np.ndarray) -> list[tuple[UsdShade.Material | None, np.ndarray]]:
    """The triangles of each bound material: GeomSubsets of the materialBind family, then the rest."""
    mesh_material = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial()[0]
    left = np.ones(len(tri_faces), dtype=bool)
    groups = []
    for subset in UsdShade.MaterialBindingAPI(prim).GetMaterialBindSubsets():
        faces = np.asarray(subset.GetIndicesAttr().Get() or [], dtype=np.int64)
        chosen = np.isin(tri_faces, faces) & left
        if chosen.any():
            material = UsdShade.MaterialBindingAPI(subset.GetPrim()).ComputeBoundMaterial()[0]
            groups.append((material if material else mesh_material, chosen))
            left &= ~chosen
    if left.any():
        groups.append((mesh_material, left))
    return [(m if m else None, mask) for m, mask in groups]


def read_geometry(prim: Usd.Prim, to_gltf: np.ndarray, time: Usd.TimeCode) -> MeshGeometry:
    """The mesh's rest points through ``to_gltf`` (column 4x4), split where UVs or normals differ."""
    mesh = UsdGeom.Mesh(prim)
    where = str(prim.GetPath())
    points = np.asarray(mesh.GetPointsAttr().Get(time) or [], dtype=np.float64).reshape(-1, 3)
    counts = np.asarray(mesh.GetFaceVertexCountsAttr().Get(time) or [], dtype=np.int64)
    corners = np.asarray(mesh.GetFaceVertexIndicesAttr().Get(time) or [], dtype=np.int64)
    if not len(points) or not len(counts) or counts.sum() != len(corners) or \
            (len(corners) and corners.max() >= len(points)):
        raise StageError("the mesh's points, faceVertexCounts and faceVertexIndices do not agree "
                         f"({len(points)} points, {len(counts)} faces, {len(corners)} indices)", where)
    tris, tri_faces = _triangles(counts)
    if mesh.GetOrientationAttr().Get() == UsdGeom.Tokens.leftHanded:
        tris = tris[:, [0, 2, 1]]
    corner_faces = np.repeat(np.arange(len(counts)), counts)
    linear = to_gltf[:3, :3]
    world = points @ linear.T + to_gltf[:3, 3]
    normal_matrix = np.linalg.inv(linear).T

    primvars = UsdGeom.PrimvarsAPI(prim)
    normal_pv = primvars.GetPrimvar("normals")
    if normal_pv and normal_pv.HasAuthoredValue():
        normals = _per_corner(normal_pv.ComputeFlattened(time), normal_pv.GetInterpolation(),
                              corners, corner_faces, "primvars:normals", where)
    elif mesh.GetNormalsAttr().HasAuthoredValue():
        normals = _per_corner(mesh.GetNormalsAttr().Get(time), mesh.GetNormalsInterpolation(),
                              corners, corner_faces, "normals", where)
    else:
        normals = None
    if normals is not None:
        normals = normals @ normal_matrix.T
    else:
        normals = smooth_normals(world, corners[tris])[corners]
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    normals = np.where(length > 1e-12, normals / np.maximum(length, 1e-12), [0.0, 1.0, 0.0])

    st = primvars.GetPrimvar("st")
    uvs = None
    if st and st.HasAuthoredValue():
        uvs = _per_corner(st.ComputeFlattened(time), st.GetInterpolation(), corners,
                          corner_faces, "primvars:st", where)[:, :2]
    key = np.column_stack([corners, np.round(normals, 6)] + ([uvs] if uvs is not None else []))
    unique, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.reshape(-1)
    source = corners[first]
    vertex_uvs = None
    if uvs is not None:
        vertex_uvs = uvs[first].copy()
        vertex_uvs[:, 1] = 1.0 - vertex_uvs[:, 1]
    groups = [(material, inverse[tris[mask]]) for material, mask in _material_groups(prim, tri_faces)]
    cavity = read_cavity(prim, len(points))
    return MeshGeometry(prim.GetName(), world[source], normals[first], vertex_uvs, source, groups,
                        None if cavity is None else cavity[source])


def _cavity_colour(cavity: np.ndarray) -> np.ndarray:
    """COLOR_0 from the cavity: linear grey (unsigned short, normalised) that three.js and
    other viewers multiply into the base colour, raised to the page's power (data/cavity.json:
    the page draws no shadows, so the term carries all of the mouth's darkening)."""
    shade = np.clip(cavity, 0.0, 1.0) ** float(cavity_parameters()["render_exponents"]["gltf"])
    rgba = np.ones((len(cavity), 4))
    rgba[:, :3] = shade[:, None]
    return np.round(rgba * 65535).astype(np.uint16)


def _influences(deformer: MeshDeformer, source: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """JOINTS_0 / WEIGHTS_0: the four strongest skeleton joints of each vertex, summing to 1."""
    idx = deformer.influence_idx[source]
    w = deformer.influence_w[source].astype(np.float64)
    if deformer.joint_index is not None:
        idx = deformer.joint_index[idx]
    merged_w = np.zeros_like(w)
    for k in range(idx.shape[1]):  # fold repeats of one joint into its first slot
        same = (idx == idx[:, k:k + 1]) & (np.arange(idx.shape[1]) < k)
        seen = same.any(axis=1)
        slot = np.where(seen, same.argmax(axis=1), k)
        np.add.at(merged_w, (np.arange(len(idx)), slot), w[:, k])
    order = np.argsort(-merged_w, axis=1, kind="stable")[:, :MAX_INFLUENCES]
    top_w = np.take_along_axis(merged_w, order, axis=1)
    top_i = np.take_along_axis(idx, order, axis=1)
    if top_w.shape[1] < MAX_INFLUENCES:
        pad = MAX_INFLUENCES - top_w.shape[1]
        top_w = np.pad(top_w, ((0, 0), (0, pad)))
        top_i = np.pad(top_i, ((0, 0), (0, pad)))
    total = top_w.sum(axis=1, keepdims=True)
    if np.any(total <= 0):
        raise StageError("some points have no joint weight; UsdSkel would leave them unskinned",
                         deformer.path)
    top_w = (top_w / total).astype(np.float32)
    top_w[:, 0] += (1.0 - top_w.sum(axis=1, dtype=np.float64)).astype(np.float32)
    top_i = np.where(top_w > 0, top_i, 0)
    return top_i, top_w


def _primary_offsets(deformer: MeshDeformer, n_points: int) -> list[np.ndarray]:
    """Each blendshape's offsets at weight 1 on every point (in-betweens are not exported)."""
    shapes = deformer.shapes
    out = []
    for breaks in shapes.breaks:
        col = next(c for w, c in breaks if w == 1.0 and c >= 0)
        out.append(shapes.matrix.column(col).reshape(n_points, 3))
    return out


#: the least normal change stored (about 0.3 degrees); smaller turns are left out, as no
#: viewer can see them and they would double the file
NORMAL_TURN = 5e-3


class _NormalDeltas:
    """A shape's NORMAL morph target: how the area-weighted normals of the mesh turn when the
    shape is on at weight 1, added to the vertex's rest normal (the viewer renormalises),
    so the lips and jaw shade as they move rather than as they rest."""

    def __init__(self, geometry: MeshGeometry, n_points: int):
        self.source = geometry.source
        self.rest = np.zeros((n_points, 3))
        self.rest[geometry.source] = geometry.points
        self.triangles = geometry.source[np.concatenate([t for _, t in geometry.groups])]
        self.rest_normals = smooth_normals(self.rest, self.triangles)

    def of(self, offsets: np.ndarray) -> np.ndarray:
        """(V, 3) normal deltas a vertex for USD-point ``offsets`` in glTF space."""
        if not np.any(offsets):
            return np.zeros((len(self.source), 3))
        turned = smooth_normals(self.rest + offsets, self.triangles) - self.rest_normals
        return turned[self.source]


def add_mesh(doc: GltfDocument, geometry: MeshGeometry, deformer: MeshDeformer | None,
             to_gltf: np.ndarray, material_index, n_points: int) -> tuple[int, list[str]]:
    """Add the mesh (and its morph targets) to ``doc``; its index and its target names."""
    attributes = {"POSITION": doc.accessor(geometry.points.astype(np.float32), ARRAY_BUFFER, bounds=True),
                  "NORMAL": doc.accessor(geometry.normals.astype(np.float32), ARRAY_BUFFER)}
    # the USD point of each vertex (exact in float32 below 2**24), for tools that map back
    attributes["_USD_POINT"] = doc.accessor(geometry.source.astype(np.float32), ARRAY_BUFFER)
    materials = [material_index(material) for material, _ in geometry.groups]
    textured = any(i is not None and "baseColorTexture" in doc.json["materials"][i]["pbrMetallicRoughness"]
                   for i in materials)
    if geometry.uvs is not None and textured:  # UVs only where a texture reads them
        attributes["TEXCOORD_0"] = doc.accessor(geometry.uvs.astype(np.float32), ARRAY_BUFFER)
    if geometry.cavity is not None:
        attributes["COLOR_0"] = doc.accessor(_cavity_colour(geometry.cavity), ARRAY_BUFFER,
                                             normalized=True)
    if deformer is not None and deformer.skinned:
        joints, weights = _influences(deformer, geometry.source)
        dtype = np.uint8 if joints.max() < 256 else np.uint16
        attributes["JOINTS_0"] = doc.accessor(joints.astype(dtype), ARRAY_BUFFER)
        attributes["WEIGHTS_0"] = doc.accessor(weights, ARRAY_BUFFER)
    targets, names = [], []
    if deformer is not None and deformer.shapes is not None:
        linear = to_gltf[:3, :3]
        normals = _NormalDeltas(geometry, n_points)
        for name, offsets in zip(deformer.shapes.names, _primary_offsets(deformer, n_points)):
            deltas = offsets[geometry.source] @ linear.T
            moved = np.flatnonzero(np.any(deltas != 0.0, axis=1))
            target = {"POSITION": doc.sparse_accessor(len(geometry.source), moved, deltas[moved])}
            turn = normals.of(offsets @ linear.T)
            turned = np.flatnonzero(np.linalg.norm(turn, axis=1) > NORMAL_TURN)
            if len(turned):
                target["NORMAL"] = doc.sparse_accessor(len(geometry.source), turned, turn[turned])
            targets.append(target)
            names.append(name)
    primitives = []
    for index, (_, triangles) in zip(materials, geometry.groups):
        tri = triangles.reshape(-1)
        dtype = np.uint16 if len(geometry.source) < 65535 else np.uint32
        primitive = {"attributes": attributes, "indices": doc.accessor(tri.astype(dtype), ELEMENT_ARRAY_BUFFER),
                     "mode": 4}
        if index is not None:
            primitive["material"] = index
        if targets:
            primitive["targets"] = targets
        primitives.append(primitive)
    item = {"name": geometry.name, "primitives": primitives}
    if names:
        item["weights"] = [0.0] * len(names)
        item["extras"] = {"targetNames": names}
    return doc.add("meshes", item), names
