"""USD mesh topology as Mitsuba triangles: fan triangulation and face-varying UV splits."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pxr import Usd, UsdGeom

from diviseme.errors import StageError


@dataclass
class RenderMesh:
    """One USD mesh as render vertices; points are gathered through ``corner_point``."""

    path: str
    triangles: np.ndarray  # (T, 3) uint32, render-vertex indices
    point_triangles: np.ndarray  # (T, 3) point indices, for normals on the shared points
    corner_point: np.ndarray  # (M,) point index of each render vertex
    uvs: np.ndarray | None  # (M, 2) float32, V flipped for Mitsuba (row 0 at the top)
    n_points: int
    triangle_face: np.ndarray | None = None  # (T,) the USD face each triangle comes from


def _fan(counts: np.ndarray, keep: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Corner-index triangles (first, i, i+1) of every kept face with three or more corners,
    and the face of each."""
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    ok = keep & (counts >= 3)
    n_tri = np.where(ok, counts - 2, 0)
    face = np.repeat(np.arange(len(counts)), n_tri)
    local = np.arange(n_tri.sum()) - np.repeat(np.cumsum(n_tri) - n_tri, n_tri)
    first = starts[face]
    return np.stack([first, first + local + 1, first + local + 2], axis=1), face


def _st(mesh: UsdGeom.Mesh, time: Usd.TimeCode, n_points: int, n_corners: int):
    """The ``st`` primvar as (values, per-corner key) or None when absent or unusable."""
    primvar = UsdGeom.PrimvarsAPI(mesh).GetPrimvar("st")
    if not primvar or not primvar.HasValue():
        return None
    values = np.array(primvar.Get(time), dtype=np.float64).reshape(-1, 2)
    interp = primvar.GetInterpolation()
    indices = primvar.GetIndices(time) if primvar.IsIndexed() else None
    if interp in (UsdGeom.Tokens.vertex, UsdGeom.Tokens.varying):
        per_point = values[np.array(indices)] if indices is not None else values
        return (per_point, None) if len(per_point) == n_points else None
    if interp == UsdGeom.Tokens.faceVarying:
        if indices is not None:
            key = np.array(indices, dtype=np.int64)
        else:
            values, key = np.unique(values, axis=0, return_inverse=True)
        return (values, key.ravel()) if len(key) == n_corners else None
    return None


def read_mesh(mesh: UsdGeom.Mesh, time: Usd.TimeCode | None = None) -> RenderMesh | None:
    """Triangles and render vertices of a mesh; None when it has no faces."""
    time = Usd.TimeCode.Default() if time is None else time
    path = str(mesh.GetPath())
    points = mesh.GetPointsAttr().Get(time)
    counts = np.array(mesh.GetFaceVertexCountsAttr().Get(time) or [], dtype=np.int64)
    indices = np.array(mesh.GetFaceVertexIndicesAttr().Get(time) or [], dtype=np.int64)
    n_points = len(points or [])
    if not len(counts) or not n_points:
        return None
    if counts.sum() != len(indices) or indices.max() >= n_points or indices.min() < 0:
        raise StageError("faceVertexCounts, faceVertexIndices and points do not agree", path)
    keep = np.ones(len(counts), dtype=bool)
    holes = mesh.GetHoleIndicesAttr().Get(time)
    if holes:
        keep[np.array(holes, dtype=np.int64)] = False
    corners, faces = _fan(counts, keep)
    if mesh.GetOrientationAttr().Get() == UsdGeom.Tokens.leftHanded:
        corners = corners[:, [0, 2, 1]]
    st = _st(mesh, time, n_points, len(indices))
    if st is None or st[1] is None:
        corner_point = np.arange(n_points)
        tri = indices[corners]
        uvs = st[0] if st is not None else None
    else:
        values, key = st
        pairs = np.stack([indices, key], axis=1)
        unique, inverse = np.unique(pairs, axis=0, return_inverse=True)
        corner_point = unique[:, 0]
        uvs = values[unique[:, 1]]
        tri = inverse.ravel()[corners]
    if uvs is not None:
        uvs = np.stack([uvs[:, 0], 1.0 - uvs[:, 1]], axis=1).astype(np.float32)
    return RenderMesh(path, tri.astype(np.uint32), indices[corners], corner_point, uvs, n_points,
                      faces)


def renderable_meshes(stage: Usd.Stage, time: Usd.TimeCode) -> list[UsdGeom.Mesh]:
    """Visible meshes of default or render purpose, in stage order."""
    out = []
    for prim in stage.Traverse():
        if not prim.IsA(UsdGeom.Mesh):
            continue
        imageable = UsdGeom.Imageable(prim)
        if imageable.ComputeVisibility(time) == UsdGeom.Tokens.invisible:
            continue
        if imageable.ComputePurpose() in (UsdGeom.Tokens.guide, UsdGeom.Tokens.proxy):
            continue
        out.append(UsdGeom.Mesh(prim))
    return out
