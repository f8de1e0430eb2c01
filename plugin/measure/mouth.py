"""Mouth measurements of a posed face: lip aperture, width, protrusion, lip-teeth distance and
how far the tongue tip shows in front of the upper teeth (mm).

The aperture counts from the head's own closed lips (measure/closure.py): the lip centres'
distance, negative where they overlap, less the gap they close to.

The face is posed by USD's own UsdSkel code at every frame: the SkelAnimation's weights
are remapped to the mesh by its SkinningQuery, applied by BlendShapeQuery, and skinned
by SkinningQuery.ComputeSkinnedPoints. Nothing here re-implements the deformation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pxr import Gf, Usd, UsdGeom, UsdSkel, Vt

from ..errors import InputError, StageError
from ..usd.open_stage import open_stage
from ..usd.schema import (
    INCISOR_EDGE,
    LANDMARKS_API,
    MOUTH_PART_LANDMARKS,
    REQUIRED_LANDMARKS,
    TONGUE_TIP,
    Speech,
    read_landmarks,
    read_speech,
)
from .closure import closed_zero, signed_gap, touch_mm

FRAME_KEYS = ("frame", "time", "phoneme", "aperture_mm", "width_mm", "protrusion_mm",
              "lip_teeth_mm", "tongue_visible_mm")

__all__ = ["FrameMeasure", "Measurement", "measure_stage", "FRAME_KEYS", "TONGUE_SHOWS_MM"]

#: A head shows the tongue when some channel of the shot carries tongueTip at least this far
#: forward against upperIncisorEdge (mm): less is the jaw's and lips' drift, not a tongue
#: shape, and the dental range is then not judged (the head cannot meet it).
TONGUE_SHOWS_MM = 2.0


@dataclass(frozen=True)
class FrameMeasure:
    frame: int
    time: float  # seconds from the first frame of the speech
    phoneme: str | None  # SAMPA, None in silence
    aperture_mm: float
    width_mm: float
    protrusion_mm: float
    lip_teeth_mm: float | None = None  # lowerLipCenter to upperIncisorEdge; None without it
    #: tongueTip in front of upperIncisorEdge along the face's forward axis (negative: behind
    #: it); None without either landmark
    tongue_visible_mm: float | None = None

    def to_dict(self) -> dict:
        def mm(value):
            return None if value is None else round(value, 4)

        return {"frame": self.frame, "time": round(self.time, 6), "phoneme": self.phoneme,
                "aperture_mm": round(self.aperture_mm, 4), "width_mm": round(self.width_mm, 4),
                "protrusion_mm": round(self.protrusion_mm, 4),
                "lip_teeth_mm": mm(self.lip_teeth_mm),
                "tongue_visible_mm": mm(self.tongue_visible_mm)}


@dataclass
class Measurement:
    stage: str
    mesh: str
    fps: float
    start_frame: int
    end_frame: int
    meters_per_unit: float
    frames: list[FrameMeasure] = field(default_factory=list)
    phonemes: list[tuple[str, float, float]] = field(default_factory=list)
    rest: dict[str, float] = field(default_factory=dict)
    animation: str | None = None  # the SkelAnimation posing the face (prim path)
    skeleton: str | None = None  # its Skeleton (prim path)
    teeth: str | None = None  # the mesh carrying upperIncisorEdge (prim path)
    tongue: str | None = None  # the mesh carrying tongueTip (prim path)
    speech: Speech | None = None  # the animation's DivisemeSpeechAPI data
    #: the furthest forward (mm) one channel of the animation at 1 carries tongueTip against
    #: upperIncisorEdge, from rest; None without an animation or either landmark
    tongue_reach_mm: float | None = None
    #: vowel group -> the aperture (mm) the head shows with the group's database centre AU
    #: at its degree, alone: the vowel's target (see vowel_targets)
    vowel_targets: dict[str, float] = field(default_factory=dict)
    #: the signed lip gap (mm) the head's lips close to: the aperture's zero (data/closure.json)
    closed_mm: float = 0.0
    closure: str = ""  # how the zero was found, in words

    @property
    def tongue_shows(self) -> bool:
        """True when some channel of the shot shows the tongue (see TONGUE_SHOWS_MM)."""
        return self.tongue_reach_mm is not None and self.tongue_reach_mm >= TONGUE_SHOWS_MM

    def column(self, key: str) -> np.ndarray:
        return np.array([np.nan if getattr(f, key) is None else getattr(f, key)
                         for f in self.frames], dtype=np.float64)

    def to_json_dict(self) -> dict:
        def peak(key):
            values = self.column(key)
            if not len(values) or np.isnan(values).all():
                return None
            i = int(np.nanargmax(values))
            return {"value": round(float(values[i]), 4), "frame": self.frames[i].frame,
                    "phoneme": self.frames[i].phoneme}

        return {
            "stage": self.stage, "mesh": self.mesh, "fps": self.fps,
            "start_frame": self.start_frame, "end_frame": self.end_frame,
            "meters_per_unit": self.meters_per_unit, "units": "mm", "teeth": self.teeth,
            "tongue": self.tongue,
            "tongue_reach_mm": None if self.tongue_reach_mm is None
            else round(self.tongue_reach_mm, 4),
            "rest": {k: round(v, 4) for k, v in self.rest.items()},
            "closed_mm": round(self.closed_mm, 4), "closure": self.closure,
            "peaks": {k: peak(k) for k in ("aperture_mm", "width_mm", "protrusion_mm",
                                           "tongue_visible_mm")},
            "vowel_targets": {k: round(v, 4) for k, v in self.vowel_targets.items()},
            "phonemes": [{"symbol": s, "start": round(a, 6), "end": round(b, 6)}
                         for s, a, b in self.phonemes],
            "frames": [f.to_dict() for f in self.frames],
        }


def _face_mesh(stage: Usd.Stage, where: str, mesh: str | None) -> Usd.Prim:
    if mesh:
        prim = stage.GetPrimAtPath(mesh)
        if not prim:
            raise StageError("no such prim", f"{where} <{mesh}>")
        return prim
    for prim in stage.Traverse():
        if prim.HasAPI(LANDMARKS_API) or prim.HasAttribute("diviseme:landmarks:names"):
            names = set(prim.GetAttribute("diviseme:landmarks:names").Get() or [])
            if names and names <= set(MOUTH_PART_LANDMARKS):
                continue  # the upper-teeth or the tongue's mesh
            return prim
    raise StageError(f"no mesh carries {LANDMARKS_API}: measuring needs the landmarks "
                     f"{', '.join(REQUIRED_LANDMARKS)} on the face mesh", where)


def _part_mesh(stage: Usd.Stage, name: str = INCISOR_EDGE) -> tuple[Usd.Prim, int] | None:
    """The mesh naming the landmark ``name`` (upperIncisorEdge, tongueTip) and that point's
    index, or None."""
    for prim in stage.Traverse():
        if prim.HasAPI(LANDMARKS_API):
            marks = read_landmarks(prim)
            if name in marks:
                return prim, marks[name]
    return None


def _part_poser(stage: Usd.Stage, name: str, where: str):
    """(mesh prim, index, _Poser) of the mesh naming landmark ``name``, or None."""
    part = _part_mesh(stage, name)
    if part is None:
        return None
    count = len(UsdGeom.PointBased(part[0]).GetPointsAttr().Get() or [])
    if not 0 <= part[1] < count:
        raise StageError(f"{name} index {part[1]} is outside the mesh's {count} points",
                         f"{where} <{part[0].GetPath()}>")
    return part[0], part[1], _Poser(stage, part[0], where)


def _skinning_query(stage: Usd.Stage, prim: Usd.Prim, where: str):
    root = UsdSkel.Root.Find(prim)
    if not root:
        raise StageError("the face mesh is not under a SkelRoot", f"{where} <{prim.GetPath()}>")
    cache = UsdSkel.Cache()
    cache.Populate(root, Usd.PrimDefaultPredicate)
    for binding in cache.ComputeSkelBindings(root, Usd.PrimDefaultPredicate):
        for query in binding.GetSkinningTargets():
            if query.GetPrim() == prim:
                return cache.GetSkelQuery(binding.GetSkeleton()), query
    raise StageError("the face mesh is not bound to a Skeleton (skel:skeleton)",
                     f"{where} <{prim.GetPath()}>")


class _Poser:
    """Poses one mesh at a time code through UsdSkel's queries."""

    def __init__(self, stage: Usd.Stage, prim: Usd.Prim, where: str):
        self.prim = prim
        self.skel_query, self.skinning = _skinning_query(stage, prim, where)
        self.mesh_xform = UsdGeom.Xformable(prim)
        self.anim = self.skel_query.GetAnimQuery()
        self.points_attr = UsdGeom.PointBased(prim).GetPointsAttr()
        self.shapes = None
        if self.skinning.HasBlendShapes():
            self.shapes = UsdSkel.BlendShapeQuery(UsdSkel.BindingAPI(prim))
            self.point_indices = self.shapes.ComputeBlendShapePointIndices()
            self.offsets = self.shapes.ComputeSubShapePointOffsets()
        self.n_shapes = len(self.skinning.GetBlendShapeOrder() or [])
        self.skel_xform = UsdGeom.Xformable(self.skel_query.GetSkeleton().GetPrim())

    def pose(self, time: Usd.TimeCode, rest: bool = False,
             channels: dict[str, float] | None = None) -> np.ndarray:
        """World points at ``time``: posed by the animation, at rest, or (``channels``) with
        the animation's named channels at those weights and the others at 0."""
        points = Vt.Vec3fArray(self.points_attr.Get(time))
        if self.shapes is not None and not rest:
            weights = Vt.FloatArray(self.n_shapes)
            if self.anim:
                anim_weights = self.anim.ComputeBlendShapeWeights(time)
                if channels is not None:
                    order = [str(t) for t in self.anim.GetBlendShapeOrder()]
                    anim_weights = Vt.FloatArray([float(channels.get(t, 0.0)) for t in order])
                mapper = self.skinning.GetBlendShapeMapper()
                if anim_weights is not None and len(anim_weights):
                    weights = mapper.Remap(anim_weights) if mapper else anim_weights
            sub_weights, shape_idx, sub_idx = self.shapes.ComputeSubShapeWeights(weights)
            self.shapes.ComputeDeformedPoints(sub_weights, shape_idx, sub_idx, self.point_indices,
                                              self.offsets, points)
        if self.skinning.HasJointInfluences():
            xforms = self.skel_query.ComputeSkinningTransforms(time)
            self.skinning.ComputeSkinnedPoints(xforms, points, time)
            to_world = self.skel_xform.ComputeLocalToWorldTransform(time)
        else:
            to_world = self.mesh_xform.ComputeLocalToWorldTransform(time)
        out = np.array(points, dtype=np.float64)
        m = np.array(to_world, dtype=np.float64).reshape(4, 4)
        if not np.allclose(m, np.eye(4)):
            out = out @ m[:3, :3] + m[3, :3]
        return out


def _forward(rest: dict[str, np.ndarray], up: np.ndarray) -> np.ndarray:
    """The face's forward axis: across the mouth crossed with up, signed by the nose."""
    across = rest["mouthCornerLeft"] - rest["mouthCornerRight"]
    forward = np.cross(across, up)
    if np.linalg.norm(forward) == 0:
        return np.array([0.0, 0.0, 1.0])
    forward /= np.linalg.norm(forward)
    mouth = 0.5 * (rest["mouthCornerLeft"] + rest["mouthCornerRight"])
    if (rest["noseTip"] - mouth).dot(forward) < 0:
        forward = -forward
    return forward


def measure_stage(path: str | Path, *, mesh: str | None = None,
                  frames: list[int] | None = None) -> Measurement:
    """Measure the mouth at every frame of the stage (or at ``frames``)."""
    where = str(path)
    stage = open_stage(path)
    from ..usd.validate.gate import refuse_unusable  # layers missing, a head not posable

    refuse_unusable(stage, where)
    prim = _face_mesh(stage, where, mesh)
    marks = read_landmarks(prim)
    missing = [n for n in REQUIRED_LANDMARKS if n not in marks]
    if missing:
        raise StageError(f"landmarks missing: {', '.join(missing)}", f"{where} <{prim.GetPath()}>")
    poser = _Poser(stage, prim, where)
    count = len(poser.points_attr.Get() or [])
    bad = {n: i for n, i in marks.items() if not 0 <= i < count}
    if bad:
        raise StageError(f"landmark indices outside the mesh's {count} points: {bad}",
                         f"{where} <{prim.GetPath()}>")
    teeth = _part_poser(stage, INCISOR_EDGE, where)
    tongue = _part_poser(stage, TONGUE_TIP, where) if teeth is not None else None
    speech = read_speech(poser.anim.GetPrim()) if poser.anim else None
    fps = stage.GetTimeCodesPerSecond()
    start = int(math.floor(stage.GetStartTimeCode()))
    end = int(math.floor(stage.GetEndTimeCode()))
    if frames is not None and stage.HasAuthoredTimeCodeRange():
        outside = [f for f in frames if not start <= f <= end]
        if outside:
            raise InputError(f"frame {outside[0]} is outside the shot, which runs {start}-{end}; "
                             "pass --frames within that range", where)
    if speech is not None:
        fps = speech.fps
    first = speech.start_frame if speech is not None else start
    to_mm = UsdGeom.GetStageMetersPerUnit(stage) * 1000.0
    up = np.array(Gf.Vec3d(0, 0, 1) if UsdGeom.GetStageUpAxis(stage) == "Z" else Gf.Vec3d(0, 1, 0))
    names = ["upperLipCenter", "lowerLipCenter", "mouthCornerLeft", "mouthCornerRight", "noseTip"]
    index = [marks[n] for n in names]

    result = Measurement(where, str(prim.GetPath()), float(fps), start, end,
                         float(UsdGeom.GetStageMetersPerUnit(stage)))
    if speech is not None:
        result.phonemes = list(zip(speech.phonemes, speech.starts, speech.ends))
        result.speech = speech
    if teeth is not None:
        result.teeth = str(teeth[0].GetPath())
    if tongue is not None:
        result.tongue = str(tongue[0].GetPath())
    if poser.anim:
        result.animation = str(poser.anim.GetPrim().GetPath())
        result.skeleton = str(poser.skel_query.GetSkeleton().GetPrim().GetPath())
    frame_list = list(frames if frames is not None else range(start, end + 1))
    if frame_list:
        result.closed_mm, result.closure = _closed_zero(poser, Usd.TimeCode(frame_list[0]),
                                                        marks, up, to_mm)
    zero = result.closed_mm
    for frame in frame_list:
        time = Usd.TimeCode(frame)
        rest = dict(zip(names, poser.pose(time, rest=True)[index]))
        posed = dict(zip(names, poser.pose(time)[index]))
        forward = _forward(rest, up)
        travel = [(posed[n] - rest[n]).dot(forward) for n in ("upperLipCenter", "lowerLipCenter")]
        seconds = (frame - first) / fps if fps else 0.0
        lip_teeth = tongue_shown = None
        if teeth is not None:
            edge = teeth[2].pose(time)[teeth[1]]
            lip_teeth = float(np.linalg.norm(posed["lowerLipCenter"] - edge)) * to_mm
            if tongue is not None:
                tip = tongue[2].pose(time)[tongue[1]]
                tongue_shown = float((tip - edge) @ forward) * to_mm
        result.frames.append(FrameMeasure(
            frame=int(frame), time=float(seconds),
            phoneme=speech.phoneme_at(seconds) if speech is not None else None,
            aperture_mm=_gap(posed, up, to_mm) - zero,
            width_mm=float(np.linalg.norm(posed["mouthCornerLeft"] - posed["mouthCornerRight"])) * to_mm,
            protrusion_mm=float(np.mean(travel)) * to_mm,
            lip_teeth_mm=lip_teeth,
            tongue_visible_mm=tongue_shown,
        ))
        if not result.rest:
            result.rest = {
                "aperture_mm": _gap(rest, up, to_mm) - zero,
                "width_mm": float(np.linalg.norm(rest["mouthCornerLeft"] - rest["mouthCornerRight"])) * to_mm,
            }
            if teeth is not None:
                edge = teeth[2].pose(time, rest=True)[teeth[1]]
                result.rest["lip_teeth_mm"] = float(np.linalg.norm(rest["lowerLipCenter"] - edge)) * to_mm
                if tongue is not None:
                    tip = tongue[2].pose(time, rest=True)[tongue[1]]
                    result.rest["tongue_visible_mm"] = float((tip - edge) @ forward) * to_mm
                    result.tongue_reach_mm = tongue_reach(teeth, tongue, time, forward, to_mm)
            result.vowel_targets = vowel_targets(poser, time, marks, to_mm, up, zero)
    return result


def _gap(points: dict[str, np.ndarray], up: np.ndarray, to_mm: float) -> float:
    """The lips' signed gap (mm): negative where they overlap."""
    return float(signed_gap(points["upperLipCenter"], points["lowerLipCenter"], up)) * to_mm


def _closed_zero(poser: _Poser, time: Usd.TimeCode, marks: dict[str, int], up: np.ndarray,
                 to_mm: float) -> tuple[float, str]:
    """The aperture's zero (mm) and how it was found: the rest gap where the lips touch at
    rest, else the lowest gap a channel of the animation at 1 brings them to."""
    lips = [marks["upperLipCenter"], marks["lowerLipCenter"]]
    upper, lower = poser.pose(time, rest=True)[lips]
    rest = float(signed_gap(upper, lower, up)) * to_mm
    reached = []
    if rest > touch_mm() and poser.anim and poser.shapes is not None:
        for channel in poser.anim.GetBlendShapeOrder():
            upper, lower = poser.pose(time, channels={str(channel): 1.0})[lips]
            reached.append(float(signed_gap(upper, lower, up)) * to_mm)
    return closed_zero(rest, reached)


def tongue_reach(teeth, tongue, time: Usd.TimeCode, forward: np.ndarray,
                 to_mm: float) -> float | None:
    """How far (mm) the channel of the animation that carries tongueTip furthest forward
    against upperIncisorEdge does so at weight 1, from rest; None without an animation."""
    poser = tongue[2]
    if not poser.anim or poser.shapes is None:
        return None

    def shown(channels=None, rest=False):
        edge = teeth[2].pose(time, rest=rest, channels=channels)[teeth[1]]
        tip = poser.pose(time, rest=rest, channels=channels)[tongue[1]]
        return float((tip - edge) @ forward) * to_mm

    at_rest = shown(rest=True)
    reach = [shown({str(c): 1.0}) - at_rest for c in poser.anim.GetBlendShapeOrder()]
    return max(reach, default=0.0)


def vowel_targets(poser: _Poser, time: Usd.TimeCode, marks: dict[str, int],
                  to_mm: float, up: np.ndarray | None = None,
                  zero: float = 0.0) -> dict[str, float]:
    """Vowel group -> the lip aperture (mm) with the group's centre AU of the bundled
    database at its degree and nothing else: what the vowel opens to when no neighbour
    takes from it. Only where the animation drives the AU by name (a head with AU shapes,
    baked or named); a head driven through a mapping gets none."""
    from ..database import default_database

    if not poser.anim or poser.shapes is None:
        return {}
    channels = {str(t) for t in poser.anim.GetBlendShapeOrder()}
    lips = [marks["upperLipCenter"], marks["lowerLipCenter"]]
    out = {}
    for group, entry in default_database().vowel_centres.items():
        if entry.action_unit in channels:
            upper, lower = poser.pose(time, channels={entry.action_unit: entry.degree})[lips]
            if up is None:
                out[group] = float(np.linalg.norm(upper - lower)) * to_mm
            else:
                out[group] = float(signed_gap(upper, lower, up)) * to_mm - zero
    return out
