"""Studio-style variants of the ICT-FaceKit head: sealed or overlapping lips, other shape sets, metres.

Each builder reads ../shared/data/heads/ict-facekit/ict-arkit-parts.usdc and writes one
stand-alone .usdc, as a studio would hand the head over:

- ``sealed``: the lower lip raised until the lip centres touch at rest;
- ``overlapping``: the lower lip raised 1 mm past the upper lip (the meshes interpenetrate);
- ``oculus``: only Oculus/ARKit-style viseme shapes (viseme_sil .. viseme_U), made from ICT's
  ARKit shapes, no jawOpen;
- ``aiueo``: only five vowel shapes (A I U E O by default; ``names`` gives another naming);
- ``no_jaw_open``: ARKit's shapes less jawOpen, with an open-vowel shape (viseme_aa) beside them;
- ``metres_z_up``: the head in metres with Z up (the Blender file's own axes, no root scale).

Run as a script to write them all: ``python tests/studio_heads.py OUTDIR [ICT.usdc]`` (the
ICT-FaceKit parts head; default: the one in ../shared/data).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
SOURCE = HERE.parent.parent / "shared" / "data" / "heads" / "ict-facekit" / "ict-arkit-parts.usdc"
FACE = "/root/Armature/Face/Face"
ANIM = "/root/Armature/Armature/Anim"
UPPER_LIP, LOWER_LIP = 5533, 5517  # ICT's inner lip centres (tests/ict_heads.py)

_L, _R = "Left", "Right"


def _both(name: str, gain: float) -> dict[str, float]:
    return {name + _L: gain, name + _R: gain}


#: Oculus viseme shapes as mixes of ICT's ARKit shapes (what a rig's author would sculpt).
OCULUS = {
    "viseme_sil": {"jawOpen": 0.02},
    "viseme_PP": {**_both("mouthPress", 0.12)},
    "viseme_FF": {"mouthRollLower": 0.5, "mouthShrugLower": 0.03, "mouthRollUpper": 0.35,
                  **_both("mouthUpperUp", 0.15), **_both("mouthLowerDown", 0.32)},
    "viseme_TH": {"jawOpen": 0.22},
    "viseme_DD": {"jawOpen": 0.2, **_both("mouthLowerDown", 0.08)},
    "viseme_kk": {"jawOpen": 0.3, **_both("mouthStretch", 0.1)},
    "viseme_CH": {"mouthPucker": 0.5, "mouthFunnel": 0.35, "jawOpen": 0.1,
                  **_both("mouthUpperUp", 0.1), **_both("mouthLowerDown", 0.15)},
    "viseme_SS": {"jawOpen": 0.09, **_both("mouthStretch", 0.4), **_both("mouthUpperUp", 0.03),
                  **_both("mouthLowerDown", 0.1)},
    "viseme_nn": {"jawOpen": 0.25},
    "viseme_RR": {"mouthPucker": 0.45, "mouthFunnel": 0.2, "jawOpen": 0.15},
    "viseme_aa": {"jawOpen": 0.75},
    "viseme_E": {"jawOpen": 0.4, **_both("mouthStretch", 0.25)},
    "viseme_I": {"jawOpen": 0.27, **_both("mouthStretch", 0.4), **_both("mouthSmile", 0.1),
                 **_both("mouthUpperUp", 0.14)},
    "viseme_O": {"jawOpen": 0.35, "mouthFunnel": 0.6, "mouthPucker": 0.35},
    "viseme_U": {"mouthPucker": 1.0, "mouthFunnel": 0.26},
}

#: Five vowel shapes, by their plain names.
VOWELS = {
    "A": {"jawOpen": 0.7},
    "I": {"jawOpen": 0.27, **_both("mouthStretch", 0.4), **_both("mouthSmile", 0.1),
          **_both("mouthUpperUp", 0.14)},
    "U": {"mouthPucker": 1.0, "mouthFunnel": 0.26},
    "E": {"jawOpen": 0.4, **_both("mouthStretch", 0.25)},
    "O": {"jawOpen": 0.35, "mouthFunnel": 0.6, "mouthPucker": 0.35},
}


def _flat(source: Path):
    from pxr import Usd

    if not source.is_file():
        raise FileNotFoundError(f"ICT-FaceKit head not found at {source}")
    return Usd.Stage.Open(Usd.Stage.Open(str(source)).Flatten())


def _shapes_of(stage, mesh):
    """Token -> (BlendShape prim, dense offsets (points x 3)) of one mesh."""
    from pxr import UsdSkel

    binding = UsdSkel.BindingAPI(mesh)
    tokens = [str(t) for t in binding.GetBlendShapesAttr().Get() or []]
    targets = binding.GetBlendShapeTargetsRel().GetTargets()
    count = len(mesh.GetAttribute("points").Get())
    out = {}
    for token, path in zip(tokens, targets):
        prim = stage.GetPrimAtPath(path)
        shape = UsdSkel.BlendShape(prim)
        offsets = np.array(shape.GetOffsetsAttr().Get(), dtype=np.float64)
        indices = shape.GetPointIndicesAttr().Get()
        dense = np.zeros((count, 3))
        if indices is None or not len(indices):
            dense[:len(offsets)] = offsets
        else:
            dense[np.array(indices)] = offsets
        out[prim.GetName()] = (token, prim, dense)
    return out


def _reshape(stage, recipes: dict[str, dict[str, float]], keep) -> None:
    """Every skinned mesh's shapes become ``recipes`` (new name -> {ARKit shape: gain}) plus
    the kept ARKit shapes (``keep(name)`` true); the others are removed."""
    from pxr import Tf, Usd, UsdSkel, Vt

    order: list[str] = []
    meshes = [p for p in Usd.PrimRange(stage.GetPrimAtPath("/root")) if p.GetTypeName() == "Mesh"]
    for prim in meshes:
        binding = UsdSkel.BindingAPI(prim)
        if not binding.GetBlendShapesAttr().HasAuthoredValue():
            continue
        shapes = _shapes_of(stage, prim)
        tokens, paths = [], []
        for name, (_, shape_prim, _) in shapes.items():
            if keep(name):
                tokens.append(name)
                paths.append(shape_prim.GetPath())
        for new, mix in recipes.items():
            dense = sum((gain * shapes[old][2] for old, gain in mix.items() if old in shapes),
                        np.zeros((len(prim.GetAttribute("points").Get()), 3)))
            moved = np.flatnonzero(np.abs(dense).max(axis=1) > 1e-9)
            if not len(moved):
                continue
            shape = UsdSkel.BlendShape.Define(stage, prim.GetPath().AppendChild(
                Tf.MakeValidIdentifier(new) if new.isascii() else f"shape_{len(tokens)}"))
            shape.CreateOffsetsAttr(Vt.Vec3fArray.FromNumpy(dense[moved].astype(np.float32)))
            shape.CreatePointIndicesAttr(Vt.IntArray.FromNumpy(moved.astype(np.int32)))
            tokens.append(new)
            paths.append(shape.GetPath())
        for name, (_, shape_prim, _) in shapes.items():
            if not keep(name):
                stage.RemovePrim(shape_prim.GetPath())
        binding.GetBlendShapesAttr().Set(tokens)
        binding.GetBlendShapeTargetsRel().SetTargets(paths)
        order += [t for t in tokens if t not in order]
    anim = UsdSkel.Animation(stage.GetPrimAtPath(ANIM))
    anim.GetBlendShapesAttr().Set(order)
    anim.GetBlendShapeWeightsAttr().Set(Vt.FloatArray(len(order)))


def _raise_lower_lip(stage, by_m: float) -> None:
    """Raise the lower lip (the points jawOpen carries down, fading with the distance from
    the lower lip centre) so that its centre stands ``by_m`` higher than the rest gap
    between the lip centres (0: the centres touch)."""
    from pxr import Vt

    mesh = stage.GetPrimAtPath(FACE)
    points = np.array(mesh.GetAttribute("points").Get(), dtype=np.float64)
    up = np.array([0.0, 0.0, 1.0])  # the file's own axes: Blender's Z up, metres
    gap = (points[UPPER_LIP] - points[LOWER_LIP]) @ up
    drop = -(_shapes_of(stage, mesh)["jawOpen"][2] @ up)
    share = np.clip(drop / drop[LOWER_LIP], 0.0, 1.0)
    share = np.clip((share - 0.15) / 0.55, 0.0, 1.0)  # the upper lip barely drops: stays put
    near = np.exp(-(np.linalg.norm(points - points[LOWER_LIP], axis=1) / 0.018) ** 2)
    points += np.outer(share * near, up) * (gap + by_m)
    mesh.GetAttribute("points").Set(Vt.Vec3fArray.FromNumpy(points.astype(np.float32)))
    mesh.GetAttribute("extent").Set(Vt.Vec3fArray.FromNumpy(
        np.array([points.min(axis=0), points.max(axis=0)], dtype=np.float32)))


def _save(stage, out: Path) -> Path:
    out.parent.mkdir(parents=True, exist_ok=True)
    stage.GetRootLayer().Export(str(out))
    return out


def sealed(out: Path, source: Path = SOURCE) -> Path:
    stage = _flat(source)
    _raise_lower_lip(stage, 0.0)
    return _save(stage, out)


def overlapping(out: Path, source: Path = SOURCE, overlap_mm: float = 1.0) -> Path:
    stage = _flat(source)
    _raise_lower_lip(stage, overlap_mm / 1000.0)
    return _save(stage, out)


def oculus(out: Path, source: Path = SOURCE) -> Path:
    stage = _flat(source)
    _reshape(stage, OCULUS, keep=lambda name: False)
    return _save(stage, out)


def aiueo(out: Path, source: Path = SOURCE, names: dict[str, str] | None = None) -> Path:
    """The five vowels; ``names`` renames them (e.g. {"A": "Fcl_MTH_A", ...} or {"A": "あ"})."""
    stage = _flat(source)
    names = names or {}
    _reshape(stage, {names.get(v, v): mix for v, mix in VOWELS.items()}, keep=lambda name: False)
    return _save(stage, out)


def no_jaw_open(out: Path, source: Path = SOURCE) -> Path:
    stage = _flat(source)
    _reshape(stage, {"viseme_aa": OCULUS["viseme_aa"]}, keep=lambda name: name != "jawOpen")
    return _save(stage, out)


def metres_z_up(out: Path, source: Path = SOURCE) -> Path:
    from pxr import UsdGeom

    stage = _flat(source)
    root = stage.GetPrimAtPath("/root")
    root.GetAttribute("xformOp:rotateXYZ").Set((0.0, 0.0, 0.0))
    root.GetAttribute("xformOp:scale").Set((1.0, 1.0, 1.0))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    return _save(stage, out)


BUILDERS = {"sealed": sealed, "overlapping": overlapping, "oculus": oculus, "aiueo": aiueo,
            "no_jaw_open": no_jaw_open, "metres_z_up": metres_z_up}


def build_all(outdir: Path, source: Path = SOURCE) -> dict[str, Path]:
    return {name: build(Path(outdir) / f"{name}.usdc", source) for name, build in BUILDERS.items()}


if __name__ == "__main__":
    if len(sys.argv) not in (2, 3):
        sys.exit("usage: python tests/studio_heads.py OUTDIR [ICT-ARKIT-PARTS.usdc]")
    source = Path(sys.argv[2]) if len(sys.argv) == 3 else SOURCE
    for name, path in build_all(Path(sys.argv[1]), source).items():
        print(f"{name:<12} {path}")
