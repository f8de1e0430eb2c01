"""Whether a head can open its jaw: a jaw joint that skins points, or shapes that lower the chin."""

from __future__ import annotations

import numpy as np

from .findings import Finding, error, listed, warning

__all__ = ["check_jaw", "jaw_joints", "jaw_parameters", "jaw_problem", "mapped_to_jaw"]


def jaw_parameters() -> dict:
    """The bundled thresholds and names (plugin/data/jaw.json)."""
    from ...datafiles import bundled

    return bundled("jaw.json", "diviseme.Jaw")


def mapped_to_jaw(shape_map) -> dict[str, float]:
    """Token -> gain (clipped to 1) of every shape ``shape_map`` drives for jaw opening: the
    row of the jaw-opening AU. A mapping's fallback for a missing jawOpen shows here as the
    shapes it puts on that row, so it counts like jawOpen itself."""
    au = jaw_parameters()["opening_action_unit"]
    if au not in shape_map.au_names:
        return {}
    row = shape_map.gains[shape_map.au_names.index(au)]
    return {shape_map.shape_names[i]: min(float(row[i]), 1.0) for i in np.flatnonzero(row > 0)}


def _is_jaw_name(joint: str) -> bool:
    last = joint.rsplit("/", 1)[-1].lower()
    return any(name.lower() in last for name in jaw_parameters()["joint_names"])


def jaw_joints(stage, binding) -> list[str]:
    """The skeleton's jaw-named joints that skin at least one point of a mesh under the head."""
    from pxr import Usd, UsdSkel

    skel = UsdSkel.Skeleton(stage.GetPrimAtPath(binding.skeleton))
    joints = [str(j) for j in (skel.GetJointsAttr().Get() or [])] if skel else []
    if not any(_is_jaw_name(j) for j in joints):
        return []
    found: set[str] = set()
    for prim in Usd.PrimRange(stage.GetPrimAtPath(binding.skel_root)):
        api = UsdSkel.BindingAPI(prim)
        indices = api.GetJointIndicesPrimvar()
        if not indices or not indices.HasValue():
            continue
        order_attr = api.GetJointsAttr()
        order = [str(j) for j in order_attr.Get()] if order_attr and order_attr.HasAuthoredValue() \
            else joints
        idx = np.asarray(indices.Get(), dtype=np.int64).reshape(-1)
        weights = api.GetJointWeightsPrimvar()
        w = np.asarray(weights.Get(), dtype=np.float64).reshape(-1) if weights and \
            weights.HasValue() else np.ones(len(idx))
        if len(w) != len(idx):
            continue  # diviseme:JointInfluences reports it
        # a set, not np.unique: that loads numpy.ma, about 15 ms of a short line's start-up
        used = set(idx[(w > 0) & (idx >= 0) & (idx < len(order))].tolist())
        found |= {order[i] for i in used if order[i] in joints and _is_jaw_name(order[i])}
    return sorted(found)


def _offsets(stage, face) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Token -> (point indices, offsets in world units) of the face mesh's shapes."""
    from pxr import UsdGeom, UsdSkel

    prim = stage.GetPrimAtPath(face.mesh)
    m = np.array(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(0), dtype=np.float64)
    rotate = m.reshape(4, 4)[:3, :3]
    targets = UsdSkel.BindingAPI(prim).GetBlendShapeTargetsRel().GetTargets()
    out = {}
    for token, target in zip(face.tokens, targets):
        shape = UsdSkel.BlendShape(stage.GetPrimAtPath(target))
        if not shape:
            continue
        offsets = np.asarray(shape.GetOffsetsAttr().Get() or [], dtype=np.float64).reshape(-1, 3)
        idx = shape.GetPointIndicesAttr().Get()
        idx = np.asarray(idx, dtype=np.int64) if idx is not None and len(idx) else \
            np.arange(len(offsets))
        if len(idx) == len(offsets):
            out[token] = (idx, offsets @ rotate)
    return out


def _drop_mm(stage, face, tokens: list[str] | None) -> tuple[float, str]:
    """How far the shape of ``tokens`` (all the face's shapes when None) that lowers the face
    most lowers it at full weight (mm): at the chin landmark when the face has one, else at
    its most lowered point. The second value says where it was measured."""
    from pxr import UsdGeom

    from .. import schema as s
    from .head_shapes import _up

    up = _up(stage)
    to_mm = UsdGeom.GetStageMetersPerUnit(stage) * 1000.0
    prim = stage.GetPrimAtPath(face.mesh)
    marks = s.read_landmarks(prim) if prim.HasAPI(s.LANDMARKS_API) else {}
    chin = marks.get("chin")
    shapes = _offsets(stage, face)
    best = 0.0
    for token in (shapes if tokens is None else [t for t in tokens if t in shapes]):
        idx, off = shapes[token]
        down = -(off @ up)
        if chin is not None:
            at = np.flatnonzero(idx == chin)
            best = max(best, float(down[at].sum()) if len(at) else 0.0)
        else:
            best = max(best, float(down.max(initial=0.0)))
    return best * to_mm, "the chin" if chin is not None else "any point of the face"


def jaw_problem(stage, binding, shape_map=None, chin_only: bool = True) -> str | None:
    """None when the head can open its jaw; else one sentence saying what it lacks.

    ``shape_map`` (the head's mapping, resolved) narrows the shapes to those it drives for
    jaw opening (``mapped_to_jaw``); without it any shape of the face mesh counts.
    ``chin_only`` judges only a face that names its chin (its landmarks say it is a face,
    and say where the jaw shows); else a face without landmarks is judged by its most
    lowered point, which only a head check reports, as a warning.
    """
    face = binding.face_mesh
    if face is None or jaw_joints(stage, binding):
        return None
    params = jaw_parameters()
    gains = mapped_to_jaw(shape_map) if shape_map is not None else None
    drop, where = _drop_mm(stage, face, None if gains is None else sorted(gains))
    if chin_only and where != "the chin":
        return None
    need = params["chin_drop_mm"] if where == "the chin" else params["point_drop_mm"]
    if drop >= need:
        return None
    au = params["opening_action_unit"]
    if gains is None:
        what = (f"no blend shape of the face mesh <{face.mesh}> lowers {where} more than "
                f"{max(drop, 0.0):.1f} mm")
    elif not gains:
        what = f"{shape_map.source} drives no shape for {au}"
    else:
        what = (f"of the shapes {shape_map.source} drives for {au} ({listed(sorted(gains))}) "
                f"none lowers {where} more than {max(drop, 0.0):.1f} mm")
    return (f"the head cannot open its jaw: no joint of <{binding.skeleton}> named like a jaw "
            f"skins a point, and {what} (a jaw opening lowers it {need:g} mm or more at full weight); give it a "
            "jaw-open shape (ARKit's jawOpen) or a jaw joint skinned to the chin, or a mapping "
            f"that drives one for {au}")


def check_jaw(ctx) -> list[Finding]:
    """A head check: the head can open its jaw (through its mapping when it has one)."""
    from ...errors import StageError
    from .head_shapes import _shape_map

    if ctx.binding is None:
        return []
    try:
        shape_map = _shape_map(ctx)[0]
    except StageError:
        shape_map = None  # no mapping binds it: judge by every shape (HeadActionUnits says why)
    problem = jaw_problem(ctx.stage, ctx.binding, shape_map)
    if problem:
        return [error("NoJawMotion", ctx.binding.skel_root, problem)]
    # no chin named: 'diviseme head landmarks' finds it from the jaw-open motion, so a
    # head that lowers no point far enough is told now, not failed
    problem = jaw_problem(ctx.stage, ctx.binding, shape_map, chin_only=False)
    return [warning("NoJawMotion", ctx.binding.skel_root, problem)] if problem else []
