"""Checks of a head asset before it is animated: binding, AU coverage, shapes, landmarks, scale.

A head stage (one whose SkelAnimations carry no time samples) is checked as a studio
would bring it: is there a SkelRoot with a Skeleton and bound meshes, does every mouth AU
reach the face mesh (by name, DivisemeActionUnitAPI or a mapping), do the shapes move
anything, are the landmarks on the mouth, is the head the size of a human head in the
stage's units, which living-head features (blinks, brows, smile, frown, head motion)
it can show, and whether its tongue can show between the teeth. Each check reports findings with advice and never raises.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .. import schema as s
from .findings import Finding, error, listed, warning
from .head_jaw import check_jaw
from .head_shapes import _shape_map, _up
from .head_tongue import check_tongue

#: A human head from the top of the skull to the chin, in metres, with generous slack for
#: a neck or shoulders in the asset (the ICT-FaceKit head with its neck is 0.34 m).
HEAD_HEIGHT_M = (0.12, 0.6)
#: Corner to corner of a human mouth at rest, in millimetres.
MOUTH_WIDTH_MM = (25.0, 90.0)
#: Inner lip centres apart at rest: more than this and they are not on the inner contour.
REST_APERTURE_MM = 15.0
#: Offsets at or below this (stage units) move nothing.
ZERO_OFFSET = 1e-7

__all__ = ["HeadContext", "head_context", "is_head_stage", "check_head", "HEAD_CHECKS"]


@dataclass
class HeadContext:
    """What the head checks share: the stage, its binding (or why it has none), a mapping."""

    stage: object
    binding: object | None
    problem: Finding | None
    mapping: object | None = None


@lru_cache(maxsize=1)
def is_head_stage(stage) -> bool:
    """True for geometry (a SkelRoot or a mesh) with no time-sampled SkelAnimation."""
    from pxr import UsdGeom, UsdSkel

    geometry = False
    for prim in stage.Traverse():
        geometry = geometry or prim.IsA(UsdSkel.Root) or prim.IsA(UsdGeom.PointBased)
        if prim.IsA(UsdSkel.Animation):
            anim = UsdSkel.Animation(prim)
            for attr in (anim.GetBlendShapeWeightsAttr(), anim.GetRotationsAttr()):
                if attr and attr.GetNumTimeSamples() > 0:
                    return False
    return geometry


def head_context(stage, mapping=None) -> HeadContext:
    """Bind the stage's first usable SkelRoot (no mapping needed to find it)."""
    from ...errors import StageError
    from ..binding import binding_for, find_heads

    try:
        roots = find_heads(stage)
    except StageError as exc:
        return HeadContext(stage, None, error("NoSkelRoot", "/", exc.message), mapping)
    first = None
    for root in roots:
        try:
            return HeadContext(stage, binding_for(stage, root, None), None, mapping)
        except StageError as exc:
            first = first or error("NoUsableSkelRoot", root, exc.message)
    return HeadContext(stage, None, first, mapping)


def check_binding(ctx: HeadContext) -> list[Finding]:
    """SkelRoot, Skeleton and meshes bound to it through skel:skeleton."""
    from pxr import UsdSkel

    if ctx.binding is None:
        return [ctx.problem]
    out = []
    for mesh in ctx.binding.mesh_shapes:
        prim = ctx.stage.GetPrimAtPath(mesh.mesh)
        if not UsdSkel.BindingAPI(prim).GetInheritedSkeleton():
            out.append(error("MeshNotBound", prim, "the mesh has blendshapes but no skel:skeleton "
                             f"(on it or an ancestor); bind it to <{ctx.binding.skeleton}> with "
                             "SkelBindingAPI so UsdSkel applies its shapes"))
        if len(mesh.tokens) != len(set(mesh.tokens)):
            out.append(error("DuplicateTokens", prim, "skel:blendShapes names a token twice; "
                             "each token must be unique on a mesh"))
    return out


def _zero_shapes(ctx: HeadContext) -> dict[str, set[str]]:
    """Mesh path -> tokens of that mesh whose BlendShape moves nothing."""
    from pxr import UsdSkel

    out: dict[str, set[str]] = {}
    for mesh in ctx.binding.mesh_shapes:
        prim = ctx.stage.GetPrimAtPath(mesh.mesh)
        targets = UsdSkel.BindingAPI(prim).GetBlendShapeTargetsRel().GetTargets()
        zero = set()
        for token, target in zip(mesh.tokens, targets):
            shape = ctx.stage.GetPrimAtPath(target)
            offsets = shape.GetAttribute("offsets").Get() if shape else None
            if offsets is None or not len(offsets) or np.abs(np.asarray(offsets)).max() <= ZERO_OFFSET:
                zero.add(token)
        out[str(mesh.mesh)] = zero
    return out


def check_action_units(ctx: HeadContext) -> list[Finding]:
    """Every mouth AU the database uses reaches the face mesh and moves it."""
    from ...errors import StageError

    if ctx.binding is None:
        return []
    face = ctx.binding.face_mesh
    try:
        shape_map, required, _ = _shape_map(ctx)
    except StageError as exc:
        if ctx.mapping is None:  # it may yet be driven through a mapping: say how to check that
            return [warning("ActionUnitsUnbound", ctx.binding.skel_root, f"{exc.message} "
                            "(check it with that mapping: diviseme head check HEAD --mapping M)")]
        return [error("ActionUnitsUnbound", ctx.binding.skel_root, exc.message)]
    received = ctx.binding.received(shape_map, required)
    zero = _zero_shapes(ctx)[str(face.mesh)]
    out = []
    column = {t: i for i, t in enumerate(shape_map.shape_names)}
    still = []
    for au in received[str(face.mesh)]:
        row = shape_map.gains[shape_map.au_names.index(au)]
        moving = [t for t in face.tokens if t in column and row[column[t]] > 0 and t not in zero]
        if not moving:
            still.append(au)
    if still:
        out.append(error("ActionUnitMovesNothing", face.mesh, f"{listed(still)} reach only "
                         "shapes whose offsets are all zero on the face: sculpt them or map "
                         "those AUs onto shapes that move"))
    missing = [au for au in required if au not in received[str(face.mesh)]]
    if missing:
        out.append(warning("FaceMissesActionUnits", face.mesh, f"{len(missing)} mouth AUs do "
                           f"not reach the face mesh ({shape_map.source}): {listed(missing)}"))
    return out


def check_shapes(ctx: HeadContext) -> list[Finding]:
    """Blendshapes whose deltas are all zero (a broken export or an unsculpted target)."""
    if ctx.binding is None:
        return []
    out = []
    zero = _zero_shapes(ctx)
    for mesh in ctx.binding.mesh_shapes:
        dead = zero[str(mesh.mesh)]
        if dead and len(dead) == len(mesh.tokens) and mesh is ctx.binding.face_mesh:
            out.append(error("AllShapesZero", mesh.mesh, f"all {len(dead)} blendshapes of the "
                             "face mesh have zero offsets, so nothing can move it; re-export "
                             "with the shape keys' deltas (not only their names)"))
        elif dead:
            names = [sh for t, sh in zip(mesh.tokens, mesh.shapes) if t in dead]
            out.append(warning("ZeroShapes", mesh.mesh, f"{len(dead)} blendshape(s) move "
                               f"nothing (all offsets zero): {listed(names)}"))
    return out


def _rest_world(ctx: HeadContext, mesh) -> np.ndarray:
    from pxr import UsdGeom

    prim = ctx.stage.GetPrimAtPath(mesh)
    points = np.asarray(UsdGeom.PointBased(prim).GetPointsAttr().Get() or [], dtype=np.float64)
    m = np.array(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(0), dtype=np.float64)
    m = m.reshape(4, 4)
    return points @ m[:3, :3] + m[3, :3] if len(points) else points


def check_landmarks(ctx: HeadContext) -> list[Finding]:
    """Landmarks on the face mesh, and on a mouth: upper lip above lower, corners apart."""
    from pxr import UsdGeom

    if ctx.binding is None:
        return []
    face = ctx.binding.face_mesh
    prim = ctx.stage.GetPrimAtPath(face.mesh)
    if not prim.HasAPI(s.LANDMARKS_API):
        return [warning("NoLandmarks", face.mesh, f"the face mesh has no {s.LANDMARKS_API}: "
                        "diviseme measure and the face camera need it; 'diviseme head landmarks "
                        "HEAD -o landmarks.usda' finds them from the shapes")]
    marks = s.read_landmarks(prim)
    points = _rest_world(ctx, face.mesh)
    if any(n not in marks or not 0 <= marks[n] < len(points) for n in s.REQUIRED_LANDMARKS):
        return []  # diviseme:FaceLandmarks reports missing and out-of-range landmarks
    p = {n: points[marks[n]] for n in s.REQUIRED_LANDMARKS}
    to_mm = UsdGeom.GetStageMetersPerUnit(ctx.stage) * 1000.0
    up = _up(ctx.stage)
    out = []
    lips = float((p["upperLipCenter"] - p["lowerLipCenter"]).dot(up)) * to_mm
    drop = _lower_lip_drop(ctx, prim, marks, up, to_mm)
    if lips < -0.5 and not (drop is not None and drop > 0.0):
        out.append(error("LipsUpsideDown", prim, f"upperLipCenter is {-lips:.1f} mm below "
                         "lowerLipCenter along the stage's up axis; swap them, or set upAxis "
                         "to the axis the face stands along"))
    elif drop is not None and drop < -0.5:
        out.append(error("LipsUpsideDown", prim, f"the widest opening drops upperLipCenter "
                         f"{-drop:.1f} mm further than lowerLipCenter: they are swapped"))
    aperture = float(np.linalg.norm(p["upperLipCenter"] - p["lowerLipCenter"])) * to_mm
    if aperture > REST_APERTURE_MM:
        out.append(error("LipsNotOnInnerContour", prim, f"the lip centres are {aperture:.1f} mm "
                         f"apart at rest; on the inner lip contour they are under "
                         f"{REST_APERTURE_MM:.0f} mm apart (the aperture is measured between them)"))
    width = float(np.linalg.norm(p["mouthCornerLeft"] - p["mouthCornerRight"])) * to_mm
    lo, hi = MOUTH_WIDTH_MM
    if not lo <= width <= hi:
        out.append(error("CornersNotOnMouth", prim, f"the mouth corners are {width:.1f} mm apart; "
                         f"a human mouth is {lo:.0f}-{hi:.0f} mm corner to corner (check the "
                         "indices and the stage's metersPerUnit)"))
    mouth = 0.5 * (p["mouthCornerLeft"] + p["mouthCornerRight"])
    if float((p["noseTip"] - mouth).dot(up)) <= 0 or float((mouth - p["chin"]).dot(up)) <= 0:
        out.append(error("FaceNotUpright", prim, "along the stage's up axis the nose tip must be "
                         "above the mouth and the chin below it; fix the landmarks or upAxis"))
    return out + _tongue_tip(ctx, p, up, to_mm)


def _lower_lip_drop(ctx: HeadContext, prim, marks: dict, up: np.ndarray,
                    to_mm: float) -> float | None:
    """How much further (mm) the widest opening (au09 through the head's shapes) drops
    lowerLipCenter than upperLipCenter: above zero for lips in their places, also lips that
    overlap at rest; None where the head cannot be posed so."""
    from ...heads.calibrate import pose_points
    from ...heads.landmarks import OPEN_AU, _opening
    from .head_shapes import _shape_map

    try:
        shape_map = _shape_map(ctx)[0]
        face = ctx.binding.face_mesh
        rest, opened = pose_points(ctx.stage, prim, [{}, _opening(ctx.binding, shape_map, face,
                                                                  OPEN_AU)])
    except Exception:  # noqa: BLE001 - a head that cannot be posed is reported elsewhere
        return None
    drop = (rest - opened) @ up * to_mm
    if not np.abs(drop).max() > 0.0:
        return None
    return float(drop[marks["lowerLipCenter"]] - drop[marks["upperLipCenter"]])


#: Where a tongue tip may lie at rest: this far behind the upper lip centre at most (mm),
#: and below the nose tip.
TONGUE_BEHIND_MM = 40.0


def _tongue_tip(ctx: HeadContext, p: dict, up: np.ndarray, to_mm: float) -> list[Finding]:
    """tongueTip where a mesh names it: behind the lips, below the nose (an info line with
    where it lies; an error off the mouth)."""
    from ...measure.mouth import _forward

    for prim in ctx.stage.Traverse():
        if not prim.HasAPI(s.LANDMARKS_API):
            continue
        marks = s.read_landmarks(prim)
        if s.TONGUE_TIP not in marks:
            continue
        points = _rest_world(ctx, prim.GetPath())
        if not 0 <= marks[s.TONGUE_TIP] < len(points):
            return []  # diviseme:FaceLandmarks reports the index
        tip = points[marks[s.TONGUE_TIP]]
        forward = _forward(p, up)
        behind = float((p["upperLipCenter"] - tip) @ forward) * to_mm
        below = float((p["noseTip"] - tip) @ up) * to_mm
        if not 0.0 <= behind <= TONGUE_BEHIND_MM or below <= 0:
            return [error("TongueTipOffMouth", prim, f"tongueTip (point {marks[s.TONGUE_TIP]}) "
                          f"lies {behind:.1f} mm behind the upper lip centre and {below:.1f} mm "
                          f"below the nose tip at rest; a tongue tip lies 0-{TONGUE_BEHIND_MM:.0f}"
                          " mm behind the lips and below the nose: pick the tip of the tongue")]
        return [Finding("info", "TongueTip", str(prim.GetPath()), f"tongueTip (point "
                        f"{marks[s.TONGUE_TIP]}) lies {behind:.1f} mm behind the upper lip centre "
                        f"and {below:.1f} mm below the nose tip at rest; diviseme measure reports "
                        "how far it shows in front of upperIncisorEdge (tongue_visible_mm)")]
    return []  # no tongue named: measure says tongue_visible_mm is not judged


def check_scale(ctx: HeadContext) -> list[Finding]:
    """Up axis and units authored, and a head the size of a human head in them."""
    from pxr import UsdGeom

    stage = ctx.stage
    out = []
    for key, value in (("upAxis", "Y"), ("metersPerUnit", "0.01 (centimetres)")):
        if not stage.HasAuthoredMetadata(key):
            out.append(warning("UnitsUnauthored", "/", f"the stage does not author {key}; other "
                               f"tools may read it otherwise: author it (diviseme expects {value})"))
    if ctx.binding is None:
        return out
    chunks = [_rest_world(ctx, m.mesh) for m in ctx.binding.mesh_shapes]
    points = np.concatenate([c for c in chunks if len(c)]) if any(len(c) for c in chunks) else None
    if points is None or not np.all(np.isfinite(points)):
        return out
    mpu = UsdGeom.GetStageMetersPerUnit(stage)
    height = float(np.ptp(points @ _up(stage))) * mpu
    lo, hi = HEAD_HEIGHT_M
    if not lo <= height <= hi:
        out.append(warning("ImplausibleSize", ctx.binding.skel_root, f"the head is {height:.3g} m "
                           f"tall with metersPerUnit {mpu:g}; a human head is {lo}-{hi} m, so "
                           "millimetres would read wrong: fix metersPerUnit or the scale"))
    return out


def check_living(ctx: HeadContext) -> list[Finding]:
    """Which living-head features the head can show: shapes for blinks, brows, emotion; joints."""
    from ...errors import StageError
    from ...motion.parameters import default_motion_parameters
    from ..joints import skeleton_rest

    if ctx.binding is None:
        return []
    out = []
    try:
        shape_map, _, living = _shape_map(ctx)
    except StageError:
        return []  # check_action_units reports it
    bound = [n for n in living if n in shape_map.au_names
             and np.any(shape_map.gains[shape_map.au_names.index(n)])]
    off = [n for n in living if n not in bound]
    if off:
        out.append(warning("LivingShapesMissing", ctx.binding.skel_root, f"{listed(off)} reach "
                           f"no shape ({shape_map.source}), so those blinks, brow raises or "
                           "emotions do nothing on this head; name shapes after them or map them"))
    joints = list(default_motion_parameters()["head_motion"]["joints"])
    rest = skeleton_rest(ctx.stage, str(ctx.binding.skeleton))
    have = list(rest.names) if rest is not None else []
    mapping = shape_map.mapping
    resolved = {j: j for j in joints if j in have}
    if mapping is not None:
        resolved.update(mapping.joints_on(have))
    absent = [j for j in joints if j not in resolved]
    if absent:
        out.append(warning("HeadMotionJointsMissing", ctx.binding.skeleton, f"the skeleton has no "
                           f"joint {listed(absent)}, so head sway and nods do nothing; its joints: "
                           f"{listed(have) or 'none'} (a mapping's \"joints\" can name them)"))
    return out


#: (validator name, doc, check) for rules.py and the head check command.
HEAD_CHECKS = (
    ("diviseme:HeadBinding", "A head has a SkelRoot with a Skeleton and meshes with "
     "blendshapes bound to it.", check_binding),
    ("diviseme:HeadActionUnits", "Every mouth AU the database uses reaches the head's face "
     "mesh (by name, DivisemeActionUnitAPI or mapping) and moves it.", check_action_units),
    ("diviseme:HeadShapes", "No blendshape of a head has offsets that are all zero.",
     check_shapes),
    ("diviseme:HeadLandmarks", "The face mesh has landmarks, on a mouth: upper lip above lower "
     "lip, corners apart, nose above and chin below; a tongueTip behind the lips.",
     check_landmarks),
    ("diviseme:HeadScale", "Up axis and units are authored and the head is the size of a human "
     "head in them.", check_scale),
    ("diviseme:HeadLiving", "The head has shapes for blinks, brows, smile and frown and the "
     "joints head motion turns.", check_living),
    ("diviseme:HeadJaw", "A head can open its jaw: a jaw joint skins a point, or the shapes "
     "its mapping drives for au09_jawOpenWide (any shape, without one) lower the chin.",
     check_jaw),
    ("diviseme:HeadTongue", "A head with a tongue has a shape that carries its tip between "
     "the teeth, so T D can show it.", check_tongue),
)


def check_head(stage, mapping=None) -> list[Finding]:
    """Every head check on ``stage``, with ``mapping`` (a Mapping, file or bundled name)."""
    ctx = head_context(stage, mapping)
    out = []
    for name, _, check in HEAD_CHECKS:
        try:
            found = check(ctx)
        except Exception as exc:  # a check reports; it never takes the run down
            found = [error("InternalError", "/", f"the check failed: {exc.__class__.__name__}: "
                           f"{exc}")]
        out += [Finding(f.severity, f.code, f.path, f.message, name) for f in found]
    return out
