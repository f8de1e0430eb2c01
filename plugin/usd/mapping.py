"""AU -> blendshape mapping files: how a head that names its shapes otherwise is driven."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..datafiles import DATA_DIR, load_json
from ..errors import DatabaseError, StageError
from ..input_files import refuse_special

SCHEMA = "diviseme.Mapping"
MAPPINGS_DIR = DATA_DIR / "mappings"

__all__ = ["Mapping", "ShapeMap", "load_mapping", "bundled_mappings", "mappable_names", "SCHEMA"]


@dataclass(frozen=True)
class Mapping:
    """Each AU as one or more (blendshape, gain) pairs; a shape's weight sums AU x gain."""

    name: str
    targets: dict[str, tuple[tuple[str, float], ...]]
    where: str = "mapping"
    optional: frozenset[str] = frozenset()  # shapes a head may lack (ARKit's tongueOut)
    joints: dict[str, tuple[str, ...]] = field(default_factory=dict)  # motion joint -> names
    #: shape -> other names a head may give it (matched case-insensitively)
    aliases: dict[str, tuple[str, ...]] = field(default_factory=dict)
    #: shape -> shapes that stand in for it on a head without it (jawOpen from an open vowel)
    fallbacks: dict[str, tuple[str, ...]] = field(default_factory=dict)

    def joints_on(self, skeleton_joints) -> dict[str, str]:
        """Head-motion joint -> the skeleton's joint for it: the same path, else a joint whose
        last name is one of the mapping's names for it (Neck, neck_01, mixamorig:Head...)."""
        joints = [str(j) for j in skeleton_joints]
        out = {}
        for motion_joint, names in self.joints.items():
            if motion_joint in joints:
                out[motion_joint] = motion_joint
                continue
            hit = next((j for name in names for j in joints if j.rsplit("/", 1)[-1] == name), None)
            if hit is not None:
                out[motion_joint] = hit
        return out

    def shapes(self) -> list[str]:
        """Every shape the mapping names, in the order it first names them."""
        seen: dict[str, None] = {}
        for pairs in self.targets.values():
            for shape, _ in pairs:
                seen.setdefault(shape, None)
        return list(seen)

    @classmethod
    def identity(cls, names: list[str], shape_of: dict[str, str] | None = None,
                 name: str = "identity") -> Mapping:
        """AU -> the shape of that name (or ``shape_of[AU]``), gain 1."""
        shape_of = shape_of or {}
        return cls(name, {au: ((shape_of.get(au, au), 1.0),) for au in names}, name)

    def renamed(self, names: dict[str, str]) -> Mapping:
        """The mapping with shapes renamed (``names``: old -> new); gains of shapes that
        become one add up, at most 1."""
        targets = {}
        for au, pairs in self.targets.items():
            summed: dict[str, float] = {}
            for shape, gain in pairs:
                new = names.get(shape, shape)
                summed[new] = min(1.0, summed.get(new, 0.0) + gain)
            targets[au] = tuple(summed.items())
        optional = frozenset(names.get(o, o) for o in self.optional)
        return Mapping(self.name, targets, self.where, optional, self.joints, self.aliases,
                       self.fallbacks)


@dataclass(frozen=True)
class ShapeMap:
    """A resolved mapping: the head's shape names and the (AUs x shapes) gain matrix."""

    au_names: tuple[str, ...]
    shape_names: tuple[str, ...]
    gains: np.ndarray  # float64, (len(au_names), len(shape_names))
    source: str  # "names", "DivisemeActionUnitAPI" or "mapping <name>"
    mapping: Mapping | None = None  # the mapping resolved (its joint names), when one was given

    @classmethod
    def from_mapping(cls, mapping: Mapping, au_names: list[str], source: str) -> ShapeMap:
        driven = {shape for au in au_names for shape, _ in mapping.targets.get(au, ())}
        shapes = [shape for shape in mapping.shapes() if shape in driven]
        column = {s: i for i, s in enumerate(shapes)}
        gains = np.zeros((len(au_names), len(shapes)), dtype=np.float64)
        for row, au in enumerate(au_names):
            for shape, gain in mapping.targets.get(au, ()):
                gains[row, column[shape]] += gain
        return cls(tuple(au_names), tuple(shapes), gains, source, mapping)

    def apply(self, weights: np.ndarray) -> np.ndarray:
        """Shape weights (frames x shapes, float32) from AU weights (frames x AUs).

        Summed AU by AU in float64 and rounded to 1e-6 rather than through a BLAS
        product, so the numbers (and the layers written from them) are the same on
        every machine.
        """
        weights = np.asarray(weights, dtype=np.float64)
        out = np.zeros((weights.shape[0], len(self.shape_names)), dtype=np.float64)
        for row in range(len(self.au_names)):
            for col in np.flatnonzero(self.gains[row]):
                out[:, col] += weights[:, row] * self.gains[row, col]
        np.clip(out, 0.0, 1.0, out=out)
        return np.round(out, 6).astype(np.float32)


def mappable_names(au_names: list[str]) -> list[str]:
    """``au_names`` and the living head's shapes (blinks, brows, emotion): what a mapping may map."""
    from ..motion.emotion import default_emotion_set

    return [*au_names, *[n for n in default_emotion_set().shape_names if n not in au_names]]


def bundled_mappings() -> list[str]:
    """Names of the mapping files shipped in diviseme/data/mappings."""
    return sorted(p.stem for p in MAPPINGS_DIR.glob("*.json"))


def _find(spec: str | Path) -> Path:
    path = Path(spec)
    refuse_special(path, StageError)
    if path.is_file():
        return path
    text = str(spec)
    if "/" not in text and "\\" not in text and not text.endswith(".json"):
        bundled = MAPPINGS_DIR / f"{text}.json"
        if bundled.is_file():
            return bundled
    raise StageError(
        f"mapping file not found; give a path to a {SCHEMA}.<N> JSON file or one of the "
        f"bundled names: {', '.join(bundled_mappings()) or '(none)'}", text)


def load_mapping(spec: str | Path, au_names: list[str] | None = None) -> Mapping:
    """A mapping from a file path or a bundled name (``arkit``), checked.

    Checks: the schema tag, every AU named is one of ``au_names`` or a living-head shape
    (blinkLeft, browRaise, smile, ...; when ``au_names`` is given), every
    shape a non-empty name with a finite gain in (0, 1], ``optional_shapes`` a list of
    names the mapping uses. Errors name the bad entry.
    """
    path = _find(spec)
    try:
        data = load_json(path, SCHEMA)
    except DatabaseError as exc:
        raise StageError(exc.message, exc.where) from None
    where = str(path)
    raw = data.get("action_units")
    if not isinstance(raw, dict) or not raw:
        raise StageError("'action_units' must be an object: AU name -> {\"shapes\": "
                         "{shape: gain}}", where)
    problems: list[str] = []
    if au_names is not None:
        au_names = mappable_names(list(au_names))
    known = set(au_names or [])
    targets: dict[str, tuple[tuple[str, float], ...]] = {}
    for au, entry in raw.items():
        label = f"action_units.{au}"
        if au_names is not None and au not in known:
            problems.append(f"{label}: not an AU of the database; known: {', '.join(au_names)}")
            continue
        shapes = entry.get("shapes") if isinstance(entry, dict) else None
        if not isinstance(shapes, dict) or not shapes:
            problems.append(f"{label}: needs \"shapes\": {{shape name: gain, ...}}")
            continue
        pairs = []
        for shape, gain in shapes.items():
            ok = (not isinstance(gain, bool) and isinstance(gain, (int, float))
                  and math.isfinite(gain) and 0.0 < gain <= 1.0)
            if not shape or not isinstance(shape, str):
                problems.append(f"{label}: a shape name is empty")
            elif not ok:
                problems.append(f"{label}.{shape}: gain {gain!r} must be a number in (0, 1]")
            else:
                pairs.append((shape, float(gain)))
        targets[au] = tuple(pairs)
    optional = data.get("optional_shapes", [])
    used = {shape for pairs in targets.values() for shape, _ in pairs}
    if not isinstance(optional, list) or not all(isinstance(o, str) for o in optional):
        problems.append("optional_shapes: expected a list of shape names")
        optional = []
    else:
        problems += [f"optional_shapes: {o!r} is not a shape the mapping uses"
                     for o in optional if o not in used]
    joints = data.get("joints", {})
    if not isinstance(joints, dict) or not all(
            isinstance(v, list) and all(isinstance(n, str) and n for n in v)
            for v in joints.values()):
        problems.append("joints: expected {head-motion joint: [names a skeleton may give it]}")
        joints = {}
    names = {}
    for key in ("aliases", "fallbacks"):
        table = data.get(key, {})
        if not isinstance(table, dict) or not all(
                isinstance(v, list) and all(isinstance(n, str) and n for n in v)
                for v in table.values()):
            problems.append(f"{key}: expected {{shape: [names]}}")
            table = {}
        # entries for shapes the mapping no longer names (a copy edited down) match nothing
        names[key] = {k: tuple(v) for k, v in table.items() if k in used}
    if problems:
        raise StageError(f"{len(problems)} problem(s) in the mapping:\n  " + "\n  ".join(problems),
                         where)
    return Mapping(str(data.get("name") or path.stem), targets, where, frozenset(optional),
                   {k: tuple(v) for k, v in joints.items()}, names["aliases"], names["fallbacks"])
