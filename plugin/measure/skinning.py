"""Numpy evaluation of UsdSkel blendshapes and linear blend skinning, vectorised per mesh.

The structure (which meshes, which shapes, which joints) is read once through the UsdSkel
API; each time code then costs one sparse mat-vec for the blendshapes (numpy's bincount over
the offsets, row by row as a CSR product sums them) and one batched matrix blend for the
joints. ``tests/test_usd_skinning.py`` holds it equal to
``UsdSkel.BakeSkinning``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pxr import Usd, UsdGeom, UsdSkel

from ..errors import StageError

__all__ = ["MeshDeformer", "SkelPoser", "smooth_normals"]


def _matrices(values) -> np.ndarray:
    """A VtMatrix4dArray (or list of GfMatrix4d) as an (n, 4, 4) float64 array."""
    return np.array([np.array(m, dtype=np.float64).reshape(4, 4) for m in values]).reshape(-1, 4, 4)


def _transform(points: np.ndarray, matrix: np.ndarray) -> np.ndarray:
    """Row-vector points times a Gf-style 4x4 matrix (translation in the last row)."""
    return points @ matrix[:3, :3] + matrix[3, :3]


def smooth_normals(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Area-weighted vertex normals of a triangle mesh (unit length; +Z where undefined)."""
    a, b, c = (points[triangles[:, i]] for i in range(3))
    face = np.cross(b - a, c - a)
    normals = np.zeros_like(points)
    for corner in range(3):
        for axis in range(3):
            normals[:, axis] += np.bincount(triangles[:, corner], face[:, axis], len(points))
    length = np.linalg.norm(normals, axis=1)
    bad = length < 1e-20
    normals[bad] = (0.0, 0.0, 1.0)
    length[bad] = 1.0
    return normals / length[:, None]


class _Offsets:
    """A (3N, K) sparse matrix of sub-shape offsets, column k the flattened offsets of
    sub-shape k, its entries ordered by row and, within a row, by column: the order a CSR
    product adds them in, so a pose comes out bit for bit as scipy.sparse's would (a
    render or a sync does not pay scipy's import for one product)."""

    def __init__(self, rows: np.ndarray, cols: np.ndarray, values: np.ndarray,
                 shape: tuple[int, int]):
        order = np.argsort(rows, kind="stable")  # columns were added in order: kept in a row
        self.rows, self.cols, self.values = rows[order], cols[order], values[order]
        self.shape = shape

    def __matmul__(self, weights: np.ndarray) -> np.ndarray:
        return np.bincount(self.rows, self.values * weights[self.cols], self.shape[0])

    def column(self, col: int) -> np.ndarray:
        """Column ``col`` as a dense (3N,) array."""
        out = np.zeros(self.shape[0])
        pick = self.cols == col
        np.add.at(out, self.rows[pick], self.values[pick])
        return out


@dataclass
class _Shapes:
    """A mesh's blendshapes as one sparse matrix of sub-shape offsets."""

    names: list[str]
    matrix: _Offsets  # (3N, K): column k = flattened offsets of sub-shape k
    #: per shape: sorted (weight, column or -1 for the rest shape) break points
    breaks: list[list[tuple[float, int]]]

    def subshape_weights(self, weights: np.ndarray) -> np.ndarray:
        """UsdSkel's piecewise-linear weights of the primary and in-between sub-shapes."""
        out = np.zeros(self.matrix.shape[1])
        for shape, w in enumerate(weights):
            pts = self.breaks[shape]
            if len(pts) == 2:  # the common case: rest and primary only
                out[pts[1][1]] += w
                continue
            keys = [p[0] for p in pts]
            seg = int(np.clip(np.searchsorted(keys, w, side="right") - 1, 0, len(pts) - 2))
            (w0, c0), (w1, c1) = pts[seg], pts[seg + 1]
            t = (w - w0) / (w1 - w0)
            if c0 >= 0:
                out[c0] += 1.0 - t
            if c1 >= 0:
                out[c1] += t
        return out


def _read_shapes(mesh_prim: Usd.Prim, binding: UsdSkel.BindingAPI, n_points: int) -> _Shapes | None:
    names = list(binding.GetBlendShapesAttr().Get() or [])
    targets = binding.GetBlendShapeTargetsRel().GetTargets()
    if not names:
        return None
    if len(targets) != len(names):
        raise StageError(
            f"skel:blendShapes names {len(names)} shapes but skel:blendShapeTargets has "
            f"{len(targets)} targets; they must pair up one to one",
            str(mesh_prim.GetPath()),
        )
    rows, cols, vals, breaks = [], [], [], []

    def add_column(indices: np.ndarray, offsets: np.ndarray) -> int:
        col = len(breaks_flat)
        breaks_flat.append(col)
        r = (indices[:, None] * 3 + np.arange(3)).ravel()
        rows.append(r)
        cols.append(np.full(len(r), col))
        vals.append(offsets.ravel())
        return col

    breaks_flat: list[int] = []
    stage = mesh_prim.GetStage()
    for name, path in zip(names, targets):
        shape = UsdSkel.BlendShape(stage.GetPrimAtPath(path))
        if not shape:
            raise StageError(f"blendshape target of {name!r} is not a BlendShape prim", str(path))
        offsets = np.array(shape.GetOffsetsAttr().Get() or [], dtype=np.float64).reshape(-1, 3)
        idx_value = shape.GetPointIndicesAttr().Get()
        if idx_value is not None and len(idx_value):
            indices = np.array(idx_value, dtype=np.int64)
        else:
            indices = np.arange(len(offsets))
        if len(indices) != len(offsets) or (len(indices) and indices.max() >= n_points):
            raise StageError(
                f"blendshape {name!r} has {len(offsets)} offsets for {len(indices)} point "
                f"indices on a mesh of {n_points} points",
                str(path),
            )
        pts = [(0.0, -1), (1.0, add_column(indices, offsets))]
        for inbetween in shape.GetInbetweens():
            ib = np.array(inbetween.GetOffsets() or [], dtype=np.float64).reshape(-1, 3)
            if len(ib) == len(indices):
                pts.append((float(inbetween.GetWeight()), add_column(indices, ib)))
        breaks.append(sorted(pts))
    matrix = _Offsets(np.concatenate(rows), np.concatenate(cols), np.concatenate(vals),
                      (n_points * 3, len(breaks_flat)))
    return _Shapes(names, matrix, breaks)


@dataclass
class MeshDeformer:
    """Everything needed to pose one mesh; built once, evaluated per time code."""

    path: str
    mesh: UsdGeom.Mesh
    shapes: _Shapes | None = None
    anim_index: np.ndarray | None = None  # mesh shape -> animation weight index (-1: none)
    joint_index: np.ndarray | None = None  # mesh joint -> skeleton joint index
    influence_idx: np.ndarray | None = None  # (N, k)
    influence_w: np.ndarray | None = None  # (N, k)
    geom_bind: np.ndarray = field(default_factory=lambda: np.eye(4))
    skel_query: UsdSkel.SkeletonQuery | None = None

    @property
    def skinned(self) -> bool:
        return self.influence_idx is not None

    def rest_points(self, time: Usd.TimeCode) -> np.ndarray:
        value = self.mesh.GetPointsAttr().Get(time)
        return np.array(value if value is not None else [], dtype=np.float64).reshape(-1, 3)

    def shape_weights(self, time: Usd.TimeCode) -> np.ndarray:
        """This mesh's blendshape weights at ``time`` (zero for shapes the animation lacks)."""
        if self.shapes is None:
            return np.zeros(0)
        weights = np.zeros(len(self.shapes.names))
        anim = self.skel_query.GetAnimQuery() if self.skel_query else None
        if anim and self.anim_index is not None:
            values = np.array(anim.ComputeBlendShapeWeights(time) or [], dtype=np.float64)
            ok = (self.anim_index >= 0) & (self.anim_index < len(values))
            weights[ok] = values[self.anim_index[ok]]
        return weights

    def skel_space_points(self, time: Usd.TimeCode, weights: np.ndarray | None = None):
        """Points after blendshapes and skinning: skeleton space when skinned, else local."""
        points = self.rest_points(time)
        if self.shapes is not None:
            w = self.shape_weights(time) if weights is None else weights
            if np.any(w):
                delta = self.shapes.matrix @ self.shapes.subshape_weights(w)
                points = points + delta.reshape(-1, 3)
        if not self.skinned:
            return points
        xforms = _matrices(self.skel_query.ComputeSkinningTransforms(time))
        if self.joint_index is not None:
            xforms = xforms[self.joint_index]
        points = _transform(points, self.geom_bind)
        blended = np.einsum("nk,nkij->nij", self.influence_w, xforms[self.influence_idx])
        return np.einsum("ni,nij->nj", points, blended[:, :3, :3]) + blended[:, 3, :3]


class SkelPoser:
    """Poses every mesh of a stage at a time code: UsdSkel blendshapes + LBS in numpy."""

    def __init__(self, stage: Usd.Stage, shapes: bool = True):
        """``shapes=False`` reads no blendshapes: every mesh posed with its shapes at zero."""
        self.stage = stage
        self._with_shapes = shapes
        self.deformers: dict[str, MeshDeformer] = {}
        self._skel_of: dict[str, Usd.Prim] = {}
        cache = UsdSkel.Cache()
        for prim in stage.Traverse():
            if prim.IsA(UsdSkel.Root):
                self._bind_root(cache, UsdSkel.Root(prim))
        for prim in stage.Traverse():
            if prim.IsA(UsdGeom.Mesh) and str(prim.GetPath()) not in self.deformers:
                self.deformers[str(prim.GetPath())] = MeshDeformer(str(prim.GetPath()),
                                                                   UsdGeom.Mesh(prim))

    def _bind_root(self, cache: UsdSkel.Cache, root: UsdSkel.Root) -> None:
        cache.Populate(root, Usd.TraverseInstanceProxies())
        for binding in cache.ComputeSkelBindings(root, Usd.TraverseInstanceProxies()):
            skel_query = cache.GetSkelQuery(binding.GetSkeleton())
            skel_joints = [str(j) for j in skel_query.GetJointOrder()]
            anim = skel_query.GetAnimQuery()
            anim_shapes = [str(s) for s in anim.GetBlendShapeOrder()] if anim else []
            for sq in binding.GetSkinningTargets():
                prim = sq.GetPrim()
                if not prim.IsA(UsdGeom.Mesh):
                    continue
                mesh = UsdGeom.Mesh(prim)
                n = len(mesh.GetPointsAttr().Get() or [])
                d = MeshDeformer(str(prim.GetPath()), mesh, skel_query=skel_query)
                if self._with_shapes:
                    d.shapes = _read_shapes(prim, UsdSkel.BindingAPI(prim), n)
                if d.shapes is not None:
                    d.anim_index = np.array([anim_shapes.index(s) if s in anim_shapes else -1
                                             for s in d.shapes.names], dtype=np.int64)
                if sq.HasJointInfluences():
                    self._read_influences(d, sq, skel_joints, n)
                self.deformers[d.path] = d
                self._skel_of[d.path] = binding.GetSkeleton().GetPrim()

    @staticmethod
    def _read_influences(d: MeshDeformer, sq, skel_joints: list[str], n: int) -> None:
        if sq.GetSkinningMethod() not in ("classicLinear", "", None):
            raise StageError(f"skinning method {sq.GetSkinningMethod()!r} is not supported; "
                             "use classicLinear", d.path)
        result = sq.ComputeVaryingJointInfluences(n)
        if not result:
            return
        indices, weights = result
        k = sq.GetNumInfluencesPerComponent()
        d.influence_idx = np.array(indices, dtype=np.int64).reshape(n, k)
        d.influence_w = np.array(weights, dtype=np.float64).reshape(n, k)
        order = sq.GetJointOrder()
        if order:
            missing = [str(j) for j in order if str(j) not in skel_joints]
            if missing:
                raise StageError(f"skel:joints names joints the skeleton lacks: {missing}", d.path)
            d.joint_index = np.array([skel_joints.index(str(j)) for j in order], dtype=np.int64)
        d.geom_bind = np.array(sq.GetGeomBindTransform(), dtype=np.float64).reshape(4, 4)

    def local_to_world(self, path: str, time: Usd.TimeCode) -> np.ndarray:
        """The matrix taking this mesh's posed points to world space."""
        d = self.deformers[path]
        # Skinned points live in skeleton space; the mesh's own transform is ignored then.
        prim = self._skel_of[path] if d.skinned else d.mesh.GetPrim()
        xf = UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(time)
        return np.array(xf, dtype=np.float64).reshape(4, 4)

    def world_points(self, path: str, time: Usd.TimeCode | float,
                     weights: np.ndarray | None = None) -> np.ndarray:
        time = Usd.TimeCode(time) if not isinstance(time, Usd.TimeCode) else time
        points = self.deformers[path].skel_space_points(time, weights)
        return _transform(points, self.local_to_world(path, time))

    def local_points(self, path: str, time: Usd.TimeCode | float) -> np.ndarray:
        """Posed points in the mesh prim's own space (what BakeSkinning writes)."""
        time = Usd.TimeCode(time) if not isinstance(time, Usd.TimeCode) else time
        d = self.deformers[path]
        world = self.world_points(path, time)
        mesh_xf = UsdGeom.Xformable(d.mesh.GetPrim()).ComputeLocalToWorldTransform(time)
        inv = np.array(mesh_xf.GetInverse(), dtype=np.float64).reshape(4, 4)
        return _transform(world, inv)

