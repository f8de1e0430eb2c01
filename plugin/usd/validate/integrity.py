"""Checks that a head's geometry can be posed at all: joints its meshes index, finite numbers, listed shapes."""

from __future__ import annotations

import numpy as np

from .findings import Finding, error, listed, warning


def _values(prim, name: str) -> np.ndarray | None:
    attr = prim.GetAttribute(name)
    if not attr or not attr.HasValue():
        return None
    value = attr.Get()
    return None if value is None else np.asarray(value, dtype=np.float64)


def _skeleton_joints(prim) -> tuple[object, list[str]] | None:
    """The skeleton bound to ``prim`` (skel:skeleton, inherited) and its joint names."""
    from pxr import UsdSkel

    skel = UsdSkel.BindingAPI(prim).GetInheritedSkeleton()
    if not skel:
        return None
    return skel, [str(j) for j in (skel.GetJointsAttr().Get() or [])]


def check_joint_influences(prim) -> list[Finding]:
    """Every joint a mesh names exists on its skeleton; every joint index is in range."""
    from pxr import UsdSkel

    binding = UsdSkel.BindingAPI(prim)
    indices_pv = binding.GetJointIndicesPrimvar()
    if not indices_pv or not indices_pv.HasValue():
        return []
    bound = _skeleton_joints(prim)
    if bound is None:
        return [error("NoSkeleton", prim, "the mesh has skel:jointIndices but no skel:skeleton "
                      "is bound to it or to a parent")]
    skel, skel_joints = bound
    order_attr = binding.GetJointsAttr()
    order = [str(j) for j in order_attr.Get()] if order_attr and order_attr.HasAuthoredValue() \
        else skel_joints
    out = []
    missing = [j for j in order if j not in skel_joints]
    if missing:
        out.append(error("MissingJoint", prim, f"skel:joints names {listed(missing)}, which "
                         f"{skel.GetPath()} does not have (its joints: {listed(skel_joints)})"))
    indices = np.asarray(indices_pv.Get(), dtype=np.int64).reshape(-1)
    bad = np.unique(indices[(indices < 0) | (indices >= len(order))]).tolist()
    if bad:
        out.append(error("JointIndexRange", prim, f"skel:jointIndices holds {listed(bad)}, but "
                         f"the mesh's joint order has {len(order)} joints (0..{len(order) - 1})"))
    weights = _values(prim, "primvars:skel:jointWeights")
    if weights is not None and not np.isfinite(weights).all():
        out.append(error("NonFiniteWeights", prim, "skel:jointWeights holds NaN or infinite values"))
    out += _influence_counts(prim, indices_pv, len(indices), weights)
    return out


def check_mesh_bound(prim) -> list[Finding]:
    """A mesh with blend shapes under a SkelRoot that holds a Skeleton is bound to a skeleton
    (else UsdSkel applies none of its shapes and it never moves). A SkelRoot without any
    Skeleton is no rig the animation could drive; binding reports it if it is the head."""
    from pxr import Usd, UsdSkel

    attr = prim.GetAttribute("skel:blendShapes")
    if not attr or not attr.Get():
        return []
    parent, bound = prim, False
    while parent and not parent.IsPseudoRoot() and not parent.IsA(UsdSkel.Root):
        rel = parent.GetRelationship("skel:skeleton")  # authored with or without the API
        bound = bound or bool(rel and rel.GetTargets())
        parent = parent.GetParent()
    if parent and parent.IsA(UsdSkel.Root):
        rel = parent.GetRelationship("skel:skeleton")
        bound = bound or bool(rel and rel.GetTargets())
    if bound or not parent or parent.IsPseudoRoot() or \
            UsdSkel.BindingAPI(prim).GetInheritedSkeleton():
        return []
    if not any(p.IsA(UsdSkel.Skeleton) for p in Usd.PrimRange(parent)):
        return []
    return [error("MeshNotBound", prim, "the mesh has blendshapes but no skel:skeleton (on it or "
                  "an ancestor), so UsdSkel applies none of them and it never moves; bind it to "
                  "the head's Skeleton with SkelBindingAPI")]


def _influence_counts(prim, indices_pv, n_indices: int, weights) -> list[Finding]:
    """One block of elementSize influences per point (vertex) or one for the mesh (constant)."""
    from pxr import UsdGeom

    size = max(1, indices_pv.GetElementSize())
    points = UsdGeom.PointBased(prim).GetPointsAttr().Get() if prim.IsA(UsdGeom.PointBased) \
        else None
    per = len(points) if indices_pv.GetInterpolation() == "vertex" and points is not None else 1
    out = []
    if n_indices != per * size:
        out.append(error("JointInfluenceCount", prim, f"skel:jointIndices has {n_indices} "
                         f"entries, but {per} {'points' if per > 1 else 'binding'} x "
                         f"elementSize {size} need {per * size}"))
    if weights is not None and len(weights) != n_indices:
        out.append(error("JointInfluenceCount", prim, f"skel:jointWeights has {len(weights)} "
                         f"entries for {n_indices} skel:jointIndices; they pair up one to one"))
    return out


def check_finite_geometry(prim) -> list[Finding]:
    """A mesh's points and a blend shape's offsets are finite numbers."""
    names = ("offsets", "normalOffsets") if prim.GetTypeName() == "BlendShape" else ("points",)
    out = []
    for name in names:
        values = _values(prim, name)
        if values is None or values.size == 0:
            continue
        rows = values.reshape(len(values), -1)
        bad = np.flatnonzero(~np.isfinite(rows).all(axis=1))
        if bad.size:
            out.append(error("NonFinitePoints", prim, f"{name} has {bad.size} NaN or infinite "
                             f"entries, at {listed(bad.tolist())}; a pose built on them is not "
                             "a shape"))
    return out


def check_shapes_listed(prim) -> list[Finding]:
    """Every BlendShape under a SkelRoot is listed by a mesh's skel:blendShapeTargets."""
    from pxr import Usd

    shapes, listed_paths = [], set()
    for child in Usd.PrimRange(prim):
        if child.GetTypeName() == "BlendShape":
            shapes.append(child)
        rel = child.GetRelationship("skel:blendShapeTargets")
        if rel:
            listed_paths.update(str(t) for t in rel.GetTargets())
    unlisted = [s for s in shapes if str(s.GetPath()) not in listed_paths]
    if not unlisted:
        return []
    from .. import schema as s

    aus = [str(x.GetPath()) for x in unlisted if x.HasAPI(s.ACTION_UNIT_API)]
    others = [str(x.GetPath()) for x in unlisted if not x.HasAPI(s.ACTION_UNIT_API)]
    out = []
    if aus:
        out.append(error("UnlistedActionUnits", prim, f"{len(aus)} AU blend shapes are listed by "
                         f"no mesh's skel:blendShapeTargets, so nothing moves with them: "
                         f"{listed(aus)}"))
    if others:
        out.append(warning("UnlistedBlendShapes", prim, f"{len(others)} blend shapes are listed "
                           f"by no mesh: {listed(others)}"))
    return out


def check_listed_targets_active(prim) -> list[Finding]:
    """Every skel:blendShapeTargets target of a mesh is present and active."""
    rel = prim.GetRelationship("skel:blendShapeTargets")
    if not rel:
        return []
    stage = prim.GetStage()
    gone = []
    for target in rel.GetTargets():
        shape = stage.GetPrimAtPath(target)
        if not shape or not shape.IsActive():
            gone.append(str(target))
    if not gone:
        return []
    return [error("MissingShapePrims", prim, f"{len(gone)} blend shapes listed in "
                  f"skel:blendShapes are missing or deactivated: {listed(gone)}")]


__all__ = ["check_joint_influences", "check_mesh_bound", "check_finite_geometry", "check_shapes_listed",
           "check_listed_targets_active"]
