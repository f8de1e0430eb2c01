"""Calibrating a mapping on a head: gains that make each AU meet the articulation table.

Each shape the mapping names is measured on the head through UsdSkel (BlendShapeQuery,
then SkinningQuery at the rest pose): how far it moves each landmark at weight 1. The
landmarks move linearly in the shape weights, so the lip aperture, mouth width,
protrusion, lip-teeth distance and the tongue tip in front of the upper incisors' edge
(tongueTip on the tongue mesh, as upperIncisorEdge on the teeth) of any AU mix follow
from those deltas. The samples
are the frames the articulation table judges, spoken by the generator in a few contexts
(data/calibration.json); the gains are solved non-negative, in [0, 1], on the shapes the
mapping already uses, so that every judged value lies inside its range with a margin.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field

import numpy as np

from ..articulation import ArticulationTable, default_articulation
from ..datafiles import bundled
from ..errors import StageError
from ..measure.closure import closed_zero, signed_gap
from ..usd.mapping import Mapping
from ..usd.schema import (
    INCISOR_EDGE,
    LANDMARKS_API,
    REQUIRED_LANDMARKS,
    TONGUE_TIP,
    read_landmarks,
)

__all__ = ["LandmarkModel", "Sample", "Calibration", "calibration_samples", "calibrate",
           "class_summary", "mapping_document", "mapping_text", "pose_points"]

LIPS = ("upperLipCenter", "lowerLipCenter")


def _parameters() -> dict:
    return bundled("calibration.json", "diviseme.Calibration")


def pose_points(stage, prim, weights_by_token: list[dict[str, float]]) -> list[np.ndarray]:
    """World points of ``prim`` for each weight set (token -> weight), posed by UsdSkel."""
    from pxr import Usd, UsdGeom, UsdSkel, Vt

    from ..measure.mouth import _skinning_query

    skel_query, skinning = _skinning_query(stage, prim, str(prim.GetPath()))
    order = [str(t) for t in (skinning.GetBlendShapeOrder() or [])]
    shapes = UsdSkel.BlendShapeQuery(UsdSkel.BindingAPI(prim)) if skinning.HasBlendShapes() else None
    if shapes is not None:
        point_indices = shapes.ComputeBlendShapePointIndices()
        offsets = shapes.ComputeSubShapePointOffsets()
    rest = UsdGeom.PointBased(prim).GetPointsAttr().Get()
    time = Usd.TimeCode.Default()
    xforms = skel_query.ComputeSkinningTransforms(time) if skinning.HasJointInfluences() else None
    holder = skel_query.GetSkeleton().GetPrim() if xforms is not None else prim
    m = np.array(UsdGeom.Xformable(holder).ComputeLocalToWorldTransform(time)).reshape(4, 4)
    out = []
    for weights in weights_by_token:
        points = Vt.Vec3fArray(rest)
        if shapes is not None and any(weights.get(t) for t in order):
            w = Vt.FloatArray([float(weights.get(t, 0.0)) for t in order])
            sub, shape_idx, sub_idx = shapes.ComputeSubShapeWeights(w)
            shapes.ComputeDeformedPoints(sub, shape_idx, sub_idx, point_indices, offsets, points)
        if xforms is not None:
            skinning.ComputeSkinnedPoints(xforms, points, time)
        p = np.array(points, dtype=np.float64)
        out.append(p @ m[:3, :3] + m[3, :3])
    return out


@dataclass
class LandmarkModel:
    """Landmarks at rest and how far each shape moves them at weight 1 (stage units)."""

    shapes: list[str]
    rest: dict[str, np.ndarray]
    deltas: dict[str, np.ndarray]  # landmark -> (shapes, 3)
    to_mm: float
    forward: np.ndarray
    up: np.ndarray | None = None  # the stage's up axis; None: the aperture is unsigned
    zero_mm: float = 0.0  # the signed lip gap the head's lips close to (measure/closure.py)
    closure: str = ""  # how the zero was found

    @classmethod
    def from_head(cls, stage, binding, shapes: list[str]) -> LandmarkModel:
        from pxr import UsdGeom

        from ..measure.mouth import _forward

        face = stage.GetPrimAtPath(binding.face_mesh.mesh)
        if not face.HasAPI(LANDMARKS_API):
            raise StageError(f"the face mesh has no {LANDMARKS_API}: calibration measures at the "
                             "landmarks; find them with 'diviseme head landmarks HEAD -o "
                             "landmarks.usda' and calibrate that layer", str(face.GetPath()))
        marks = read_landmarks(face)
        missing = [n for n in REQUIRED_LANDMARKS if n not in marks]
        if missing:
            raise StageError(f"landmarks missing: {', '.join(missing)}", str(face.GetPath()))
        places = [(face, {n: marks[n] for n in REQUIRED_LANDMARKS})]
        for part in (INCISOR_EDGE, TONGUE_TIP):  # on the face, a teeth or a tongue mesh
            for prim in stage.Traverse():
                if prim.HasAPI(LANDMARKS_API) and part in read_landmarks(prim):
                    held = next((names for p, names in places if p == prim), None)
                    if held is None:
                        held = {}
                        places.append((prim, held))
                    held[part] = read_landmarks(prim)[part]
                    break
        rest, deltas = {}, {}
        for prim, names in places:
            mesh = next(m for m in binding.mesh_shapes if m.mesh == prim.GetPath()) \
                if prim.GetPath() in [m.mesh for m in binding.mesh_shapes] else None
            sets = [{}] + [{t: 1.0 for t in (mesh.tokens_of(s) if mesh else [])} for s in shapes]
            posed = pose_points(stage, prim, sets)
            for name, index in names.items():
                rest[name] = posed[0][index]
                deltas[name] = np.array([p[index] - posed[0][index] for p in posed[1:]])
        up = np.array([0.0, 0.0, 1.0]) if UsdGeom.GetStageUpAxis(stage) == "Z" else np.array(
            [0.0, 1.0, 0.0])
        to_mm = UsdGeom.GetStageMetersPerUnit(stage) * 1000.0
        model = cls(list(shapes), rest, deltas, to_mm, _forward(rest, up), up)
        gaps = model.gaps(np.vstack([np.zeros(len(shapes)), np.eye(len(shapes))]))
        model.zero_mm, model.closure = closed_zero(float(gaps[0]), [float(g) for g in gaps[1:]])
        return model

    def gaps(self, weights: np.ndarray) -> np.ndarray:
        """The lips' signed gap (mm, negative where they overlap) for each row of weights."""
        upper, lower = (self.rest[n] + weights @ self.deltas[n] for n in LIPS)
        if self.up is None:
            return np.linalg.norm(upper - lower, axis=-1) * self.to_mm
        return signed_gap(upper, lower, self.up) * self.to_mm

    def measure(self, weights: np.ndarray) -> dict[str, float | None]:
        """The table's quantities with the shapes at ``weights`` (one per shape)."""
        many = self.measure_many(np.asarray(weights, dtype=np.float64)[None, :])
        return {k: None if v is None else float(v[0]) for k, v in many.items()}

    def measure_many(self, weights: np.ndarray) -> dict[str, np.ndarray | None]:
        """The quantities for each row of ``weights`` (poses x shapes) at once."""
        p = {n: self.rest[n] + weights @ self.deltas[n] for n in self.rest}
        rest_width = np.linalg.norm(self.rest["mouthCornerLeft"] - self.rest["mouthCornerRight"])
        width = np.linalg.norm(p["mouthCornerLeft"] - p["mouthCornerRight"], axis=1)
        travel = [(p[n] - self.rest[n]) @ self.forward for n in LIPS]
        edge, tip = p.get(INCISOR_EDGE), p.get(TONGUE_TIP)
        return {
            "aperture_mm": self.gaps(weights) - self.zero_mm,
            "width_ratio": width / rest_width,
            "protrusion_mm": 0.5 * (travel[0] + travel[1]) * self.to_mm,
            "lip_teeth_mm": None if edge is None
            else np.linalg.norm(p[LIPS[1]] - edge, axis=1) * self.to_mm,
            "tongue_visible_mm": None if edge is None or tip is None
            else ((tip - edge) @ self.forward) * self.to_mm,
        }


@dataclass(frozen=True)
class Sample:
    """One judged frame: the phone, its class and ranges, and the AU weights there."""

    phoneme: str
    context: str
    class_name: str
    ranges: dict
    au_weights: np.ndarray


def calibration_samples(au_names: list[str], table: ArticulationTable | None = None,
                        params: dict | None = None) -> list[Sample]:
    """Every class's phonemes spoken in the contexts of data/calibration.json."""
    from ..generator import generate
    from ..phonemes import default_phoneme_set
    from ..utterance import Phone, Utterance

    table = table or default_articulation()
    params = params or _parameters()
    kinds = default_phoneme_set()
    pause = float(params["pause"])
    out = []
    for cls in table.classes:
        for phoneme in cls.phonemes:
            vowel = kinds.kind(phoneme) in ("vowel", "diphthong")
            contexts = params["vowel_contexts"] if vowel else params["consonant_contexts"]
            for context, d in ((c, float(d)) for c in contexts for d in params["phone_durations"]):
                symbols = [phoneme if x == "X" else x for x in context.split()]
                phones, clock, target = [Phone("_", 0.0, pause)], pause, None
                for symbol, marker in zip(symbols, context.split()):
                    length = pause if symbol == "_" else d
                    stress = 1 if kinds.kind(symbol) in ("vowel", "diphthong") else None
                    phones.append(Phone(symbol, clock, clock + length, stress=stress))
                    if marker == "X":
                        target = phones[-1]
                    clock += length
                phones.append(Phone("_", clock, clock + pause))
                tracks = generate(Utterance(phones=tuple(_merged(phones))))
                t = target.start + cls.at * (target.end - target.start)
                row = int(math.floor(t * float(tracks.fps) + 0.5))
                weights = np.zeros(len(au_names))
                for i, au in enumerate(tracks.au_names):
                    if au in au_names:
                        weights[au_names.index(au)] = tracks.weights[row, i]
                out.append(Sample(phoneme, f"{' '.join(symbols)} ({d:g} s)", cls.name,
                                  dict(cls.ranges), weights))
    return out


def _merged(phones: list) -> list:
    """Adjacent pauses as one (a context that starts or ends with one)."""
    from ..utterance import Phone

    out = []
    for p in phones:
        if out and p.symbol == "_" and out[-1].symbol == "_":
            out[-1] = Phone("_", out[-1].start, p.end)
        else:
            out.append(p)
    return out


@dataclass
class Calibration:
    """The gains before and after, and the values judged with each."""

    au_names: list[str]
    shapes: list[str]
    before: np.ndarray  # (AUs, shapes)
    after: np.ndarray
    samples: list[Sample]
    model: LandmarkModel
    cost: tuple[float, float] = (0.0, 0.0)
    notes: list[str] = field(default_factory=list)

    def values(self, gains: np.ndarray, sample: Sample) -> dict[str, float | None]:
        return self.model.measure(np.clip(sample.au_weights @ gains, 0.0, 1.0))

    def au_values(self, gains: np.ndarray, au: str) -> dict[str, float | None]:
        return self.model.measure(np.clip(gains[self.au_names.index(au)], 0.0, 1.0))

    def failures(self, gains: np.ndarray) -> list[tuple[Sample, str, float]]:
        out = []
        for sample in self.samples:
            values = self.values(gains, sample)
            for quantity, rng in sample.ranges.items():
                v = values.get(quantity)
                if v is not None and not rng.contains(v):
                    out.append((sample, quantity, v))
        return out

    def out_of_bounds(self, bounds: dict | None = None) -> list[tuple[str, str, float, tuple]]:
        """(AU, quantity, value, (low, high)) of every AU at weight 1 whose fitted value lies
        outside the bounds of data/calibration.json (fit_bounds)."""
        bounds = bounds if bounds is not None else _parameters()["fit_bounds"]
        out = []
        for au in self.au_names:
            if not self.after[self.au_names.index(au)].any():
                continue
            values = self.au_values(self.after, au)
            for quantity, (low, high) in bounds.items():
                v = values.get(quantity)
                if v is not None and not low <= v <= high:
                    out.append((au, quantity, float(v), (float(low), float(high))))
        return out

    def mapping(self, original: Mapping) -> dict[str, dict[str, float]]:
        """AU -> {shape: gain}: the calibrated gains in the original's order and shapes.

        A shape the solve drove to zero keeps the smallest gain a mapping may hold
        (0.001), so the mapping still names what its author chose; a shape this head
        lacks (an optional one) keeps its gain.
        """
        out = {}
        for au, pairs in original.targets.items():
            if au not in self.au_names:
                out[au] = dict(pairs)
                continue
            row = self.after[self.au_names.index(au)]
            out[au] = {shape: (max(0.001, round(float(row[self.shapes.index(shape)]), 3))
                               if shape in self.shapes else gain) for shape, gain in pairs}
        return out


def _targets(samples: list[Sample], params: dict):
    """(row, quantity, low, high, weight) of every judged range, moved inward by the margin."""
    margins, weights = params["margins"], params.get("class_weights", {})
    by_class = params.get("class_margins", {})
    out = []
    for row, sample in enumerate(samples):
        for quantity, rng in sample.ranges.items():
            m = float(by_class.get(sample.class_name, {}).get(quantity, margins.get(quantity, 0.0)))
            out.append((row, quantity, None if rng.low is None else rng.low + m,
                        None if rng.high is None else rng.high - m,
                        float(weights.get(sample.class_name, 1.0))))
    return out


class _Targets:
    """The judged ranges of ``_targets`` as arrays, in their order, for one vectorised miss."""

    def __init__(self, targets, width_mm: float):
        self.quantities = list(dict.fromkeys(q for _, q, _, _, _ in targets))
        self.kind = np.array([self.quantities.index(q) for _, q, _, _, _ in targets], dtype=int)
        self.row = np.array([r for r, _, _, _, _ in targets], dtype=int)
        self.low = np.array([np.nan if lo is None else lo for _, _, lo, _, _ in targets])
        self.high = np.array([np.nan if hi is None else hi for _, _, _, hi, _ in targets])
        self.weight = np.array([w for *_, w in targets], dtype=np.float64)
        self.scale = np.array([width_mm if q == "width_ratio" else 1.0
                               for _, q, _, _, _ in targets])

    def misses(self, values: dict) -> np.ndarray:
        """Each judged value's distance outside its range, scaled and weighted; targets of a
        quantity the head cannot measure are left out."""
        table = np.full((len(self.quantities), len(next(v for v in values.values()
                                                          if v is not None))), np.nan)
        known = np.zeros(len(self.quantities), dtype=bool)
        for i, q in enumerate(self.quantities):
            if values.get(q) is not None:
                table[i], known[i] = values[q], True
        keep = known[self.kind]
        v = table[self.kind[keep], self.row[keep]]
        low, high = self.low[keep], self.high[keep]
        below = np.where(np.isnan(low), 0.0, np.maximum(0.0, low - v))
        above = np.where(np.isnan(high), 0.0, np.maximum(0.0, v - high))
        return (below + above) * self.scale[keep] * self.weight[keep]


def _residuals(gains, index, weights, targets, model, base, params, width_mm, au_names):
    full = np.zeros_like(base)
    full[index] = gains
    values = model.measure_many(np.clip(weights @ full, 0.0, 1.0))
    out = list(targets.misses(values))
    widest = params.get("widest")
    if widest in au_names:
        apertures = model.measure_many(np.clip(full, 0.0, 1.0))["aperture_mm"]
        out.extend(float(params.get("widest_weight", 1.0))
                   * np.maximum(0.0, apertures - apertures[au_names.index(widest)]))
    out.extend(math.sqrt(params["regularisation"]) * (gains - base[index]))
    return np.array(out)


def calibrate(stage, binding, mapping: Mapping, au_names: list[str],
              table: ArticulationTable | None = None) -> Calibration:
    """Solve the mapping's gains on this head so the table's judged frames meet it."""
    from scipy.optimize import least_squares

    params = _parameters()
    shapes = [s for s in mapping.shapes() if binding.face_mesh.tokens_of(s)
              or binding.tokens_of(s)]
    model = LandmarkModel.from_head(stage, binding, shapes)
    before = np.zeros((len(au_names), len(shapes)))
    for i, au in enumerate(au_names):
        for shape, gain in mapping.targets.get(au, ()):
            if shape in shapes:
                before[i, shapes.index(shape)] += gain
    samples = calibration_samples(au_names, table, params)
    index = np.nonzero(before > 0)
    width_mm = float(np.linalg.norm(model.rest["mouthCornerLeft"] - model.rest["mouthCornerRight"])
                     ) * model.to_mm
    weights = np.array([sample.au_weights for sample in samples])
    args = (index, weights, _Targets(_targets(samples, params), width_mm), model, before,
            params, width_mm, list(au_names))
    start = _residuals(before[index], *args)
    fit = least_squares(_residuals, before[index], bounds=(0.0, 1.0), args=args,
                        max_nfev=int(params["max_evaluations"]))
    after = np.zeros_like(before)
    after[index] = fit.x
    result = Calibration(list(au_names), shapes, before, after, samples, model,
                         (float(start @ start), float(fit.fun @ fit.fun)))
    if INCISOR_EDGE not in model.rest:
        result.notes.append(f"no {INCISOR_EDGE} landmark: lip_teeth_mm (labiodentals) is not "
                            "calibrated; add it on the upper teeth")
    elif TONGUE_TIP not in model.rest:
        result.notes.append(f"no {TONGUE_TIP} landmark: tongue_visible_mm (dentals) is not "
                            "calibrated; add it on the tongue")
    return result


def class_summary(result: Calibration) -> list[dict]:
    """Per class and quantity: the range and, before and after, min, max and passes."""
    rows: dict[tuple[str, str], dict] = {}
    for gains, when in ((result.before, "before"), (result.after, "after")):
        for sample in result.samples:
            values = result.values(gains, sample)
            for quantity, rng in sample.ranges.items():
                v = values.get(quantity)
                row = rows.setdefault((sample.class_name, quantity), {
                    "class": sample.class_name, "quantity": quantity, "range": rng.describe()})
                side = row.setdefault(when, {"min": math.inf, "max": -math.inf, "ok": 0, "n": 0})
                if v is None:
                    continue
                side["min"], side["max"] = min(side["min"], v), max(side["max"], v)
                side["n"] += 1
                side["ok"] += int(rng.contains(v))
    return list(rows.values())


def mapping_document(raw: dict, result: Calibration, original: Mapping, head: str) -> dict:
    """The mapping file's JSON with the calibrated gains (reasons and the rest kept)."""
    gains = result.mapping(original)
    doc = dict(raw)
    units = {}
    for au, entry in raw["action_units"].items():
        units[au] = {**entry, "shapes": gains.get(au, entry["shapes"])}
    doc["action_units"] = units
    used = {shape for entry in units.values() for shape in entry["shapes"]}
    for key in ("aliases", "fallbacks"):  # the shapes now carry the head's own names
        if key in doc:
            doc[key] = {k: v for k, v in doc[key].items() if k in used}
            if not doc[key]:  # nothing left to match: the table and its reason go
                doc.pop(key)
                doc.pop(f"{key}_reason", None)
    doc["calibrated_on"] = head
    return doc


def mapping_text(doc: dict) -> str:
    """The mapping as the bundled files are laid out: one line for each AU's shapes."""
    dump = json.dumps
    lines = ["{"]
    keys = list(doc)
    for n, key in enumerate(keys):
        end = "," if n < len(keys) - 1 else ""
        if key != "action_units":
            lines.append(f"  {dump(key)}: {dump(doc[key], ensure_ascii=False)}{end}")
            continue
        lines.append('  "action_units": {')
        units = list(doc[key].items())
        for m, (au, entry) in enumerate(units):
            lines.append(f"    {dump(au)}: {{")
            fields = list(entry.items())
            for k, (field_name, value) in enumerate(fields):
                comma = "," if k < len(fields) - 1 else ""
                lines.append(f"      {dump(field_name)}: {dump(value, ensure_ascii=False)}{comma}")
            lines.append("    }" + ("," if m < len(units) - 1 else ""))
        lines.append("  }" + end)
    lines.append("}")
    return "\n".join(lines) + "\n"
