"""Where the shot camera stands: the face from its posed points, head and shoulders on a body."""

from __future__ import annotations

import numpy as np
from pxr import Gf, Usd, UsdGeom

from .schema import LANDMARK_INDICES, LANDMARK_NAMES

__all__ = ["GATE_MM", "camera_frame", "face_marks", "head_region", "posed_points"]

GATE_MM = (36.0, 27.0)  # 4:3, the shape of the review renders (640x480, 320x240)
WHOLE_HEAD_MM = 50.0
FACE_MM = 70.0  # a portrait lens on a 36 mm wide gate
FACE_YAW_DEG = 20.0  # three-quarter enough that lip protrusion reads in profile
FACE_PITCH_DEG = 3.0
#: Posed geometry reaching further below the chin than this many face thirds (nose tip to
#: chin) is a body, not a head with its neck: ICT-FaceKit's neck ends 1.5 thirds below.
BODY_BELOW_THIRDS = 4.0
#: Head and shoulders: from the top of the head (this many thirds above the nose tip) to the
#: upper chest (this many below the chin), the shoulders' width fitting a 4:3 frame.
HEAD_SHOULDERS_THIRDS = (2.4, 3.6)
#: the mesh whose landmarks frame the face: the one holding the inner upper lip
FACE_LANDMARK = "upperLipCenter"


def look(eye: np.ndarray, forward: np.ndarray, up: np.ndarray) -> Gf.Matrix4d:
    """Camera-to-world: the camera at ``eye`` looking along ``-forward``, ``up`` kept upright."""
    z_axis = forward / np.linalg.norm(forward)
    x_axis = np.cross(up, z_axis)
    x_axis /= np.linalg.norm(x_axis)
    y_axis = np.cross(z_axis, x_axis)
    rows = [[*x_axis, 0.0], [*y_axis, 0.0], [*z_axis, 0.0], [*eye, 1.0]]
    rows = [[round(float(v), 6) + 0.0 for v in row] for row in rows]
    return Gf.Matrix4d(*[v for row in rows for v in row])


def posed_points(stage: Usd.Stage, root: Usd.Prim,
                 time: Usd.TimeCode | None = None) -> dict[str, np.ndarray]:
    """World points of every mesh under ``root`` as UsdSkel poses them at rest (the skeleton's
    rest pose or its animation at ``time``, blend shapes at zero): a skeleton that stands
    the character up moves its face far from the authored points."""
    from ..errors import StageError
    from ..measure.skinning import SkelPoser

    time = Usd.TimeCode.EarliestTime() if time is None else time
    try:
        poser = SkelPoser(stage, shapes=False)  # at rest: the shapes add nothing
    except StageError:
        poser = None  # the gate names what is wrong; frame the authored points meanwhile
    cache = UsdGeom.XformCache(time)
    out = {}
    for prim in Usd.PrimRange(root):
        if not prim.IsA(UsdGeom.Mesh):
            continue
        path = str(prim.GetPath())
        d = poser.deformers.get(path) if poser is not None else None
        if d is not None:
            weights = np.zeros(len(d.shapes.names)) if d.shapes is not None else None
            pts = poser.world_points(path, time, weights)
        else:
            pts = np.array(UsdGeom.Mesh(prim).GetPointsAttr().Get(time) or [], dtype=np.float64)
            m = np.array(cache.GetLocalToWorldTransform(prim), dtype=np.float64).reshape(4, 4)
            pts = pts.reshape(-1, 3) @ m[:3, :3] + m[3, :3]
        if len(pts) and np.all(np.isfinite(pts)):
            out[path] = pts
    return out


def face_marks(stage: Usd.Stage, root: Usd.Prim,
               posed: dict[str, np.ndarray]) -> tuple[dict[str, np.ndarray], str | None]:
    """The posed world positions of the landmarks of the mesh holding upperLipCenter (not
    the teeth's or tongue's point, not the first mesh that names any), and that mesh."""
    for prim in Usd.PrimRange(root):
        names, indices = prim.GetAttribute(LANDMARK_NAMES), prim.GetAttribute(LANDMARK_INDICES)
        if not (names and indices and names.Get() and FACE_LANDMARK in names.Get()):
            continue
        points = posed.get(str(prim.GetPath()))
        if points is None:
            continue
        marks = {n: points[i] for n, i in zip(names.Get(), indices.Get()) if 0 <= i < len(points)}
        return marks, str(prim.GetPath())
    return {}, None


def _third(marks: dict[str, np.ndarray], up: np.ndarray) -> float:
    """The face's lower third: nose tip to chin along ``up`` (0 when not known)."""
    if not {"noseTip", "chin"} <= set(marks):
        return 0.0
    return float((marks["noseTip"] - marks["chin"]).dot(up))


def head_region(points: np.ndarray, marks: dict[str, np.ndarray],
                up: np.ndarray) -> np.ndarray | None:
    """The points of a body's head and shoulders; None when ``points`` are a head already
    (no more below the chin than a neck) or the face's landmarks are not known."""
    third = _third(marks, up)
    if third <= 0 or not len(points):
        return None
    height = points @ up
    chin, nose = float(marks["chin"] @ up), float(marks["noseTip"] @ up)
    if chin - float(height.min()) <= BODY_BELOW_THIRDS * third:
        return None
    above, below = HEAD_SHOULDERS_THIRDS
    keep = (height >= chin - below * third) & (height <= nose + above * third)
    return points[keep] if keep.any() else None


def _face_framing(marks: dict[str, np.ndarray], centre: np.ndarray, up: np.ndarray,
                  body: bool):
    """Brows to just below the chin, a little below the nose, from three-quarter left; on a
    body, the top of the head to the upper chest.

    The face's thirds are near equal, so the nose-to-chin height places the brows too.
    """
    mouth = 0.5 * (marks["mouthCornerLeft"] + marks["mouthCornerRight"])
    nose, chin = marks["noseTip"], marks["chin"]
    ahead = nose - centre
    ahead -= up * ahead.dot(up)
    third = float((nose - chin).dot(up))
    if np.linalg.norm(ahead) <= 0 or third <= 0:
        return None
    ahead /= np.linalg.norm(ahead)
    side = np.cross(up, ahead)
    if body:
        above, below = HEAD_SHOULDERS_THIRDS
        top, bottom = nose.dot(up) + above * third, chin.dot(up) - below * third
        target = mouth + up * (0.5 * (top + bottom) - mouth.dot(up))
        span = top - bottom
    else:
        target = mouth + up * ((nose - mouth).dot(up) - 0.2 * third)  # a little below the nose
        span = 2.9 * third  # brows (one third above the nose) to below the chin, with margin
    distance = FACE_MM * span / GATE_MM[1]
    yaw, pitch = np.radians(FACE_YAW_DEG), np.radians(FACE_PITCH_DEG)
    forward = np.cos(pitch) * (np.cos(yaw) * ahead + np.sin(yaw) * side) + np.sin(pitch) * up
    return look(target + forward * distance, forward, up), distance, FACE_MM


def camera_frame(stage: Usd.Stage, skel_root: str, up_axis: str):
    """(camera transform, distance, focal length in mm) framing the head; None if it has no size.

    From the posed points: a head with face landmarks gets a portrait close-up of the face
    (a body: head and shoulders); one without them the whole head from the front.
    """
    root = stage.GetPrimAtPath(skel_root)
    posed = posed_points(stage, root)
    if not posed:
        return None
    everything = np.concatenate(list(posed.values()))
    up = np.array([0.0, 0.0, 1.0]) if up_axis == "Z" else np.array([0.0, 1.0, 0.0])
    forward = np.array([0.0, -1.0, 0.0]) if up_axis == "Z" else np.array([0.0, 0.0, 1.0])
    marks, face = face_marks(stage, root, posed)
    region = head_region(everything, marks, up)
    subject = region if region is not None else everything
    lo, hi = subject.min(axis=0), subject.max(axis=0)
    if not np.all(np.isfinite(lo)) or np.max(hi - lo) <= 0:
        return None
    centre = 0.5 * (lo + hi)
    if {"noseTip", "chin", "mouthCornerLeft", "mouthCornerRight"} <= set(marks):
        framed = _face_framing(marks, centre, up, region is not None)
        if framed is not None:
            return framed
    if {"noseTip", "mouthCornerLeft", "mouthCornerRight"} <= set(marks):
        # the face's own forward: nose tip ahead of the mouth
        mouth = 0.5 * (marks["mouthCornerLeft"] + marks["mouthCornerRight"])
        ahead = marks["noseTip"] - centre
        ahead -= up * ahead.dot(up)
        if np.linalg.norm(ahead) > 0:
            forward = ahead / np.linalg.norm(ahead)
        centre = centre + up * (mouth - centre).dot(up) * 0.5
    height = max(float((hi - lo).dot(up)), float(np.max(hi - lo)) * 0.5)
    depth = float(np.abs(hi - lo).dot(np.abs(forward)))
    half_fov = np.arctan(20.25 / (2 * WHOLE_HEAD_MM))  # the whole head on a 16:9 gate's height
    distance = 0.55 * height / np.tan(half_fov) + 0.5 * depth
    return look(centre + forward * distance, forward, up), distance, WHOLE_HEAD_MM
