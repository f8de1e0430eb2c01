"""What Blender must see in each shot: weights per mesh and frame, timing, joint motion.

Runs in diviseme's own environment (.venv). For every committed sample shot, and for a
shot spoken over the ICT-FaceKit five-mesh head (../shared/data, with landmarks found by
diviseme head landmarks), writes OUT/<name>/expected.json: the stage's frame range and
frame rate; for each skinned mesh the weight of each of its shape tokens at every frame as
UsdSkel resolves them; each animated joint's rotation away from its rest pose in degrees
at every frame; and the frames of the widest open vowel and the tightest bilabial with the
mouth's landmark points (for the render check). It also bakes the arkit mapping into
that head (diviseme head bake --flatten) and writes OUT/ict-baked/head.json: each mesh's
shape keys and material, the skeleton's joints and bind positions.
interop/blender_check.py compares them.

    .venv/bin/python interop/expected.py -o out/interop
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
from pxr import Usd, UsdSkel

import diviseme  # noqa: F401  (registers the schema before any stage is opened)

REPO = Path(__file__).resolve().parent.parent
ICT = REPO.parent / "shared" / "data" / "heads" / "ict-facekit" / "ict-arkit-parts.usdc"
OPEN, BILABIAL = ("A:", "{", "aI", "aU", "Q", "V"), ("p", "b", "m")


def _angle_deg(q_rest: np.ndarray, q: np.ndarray) -> float:
    """Rotation angle of q_rest^-1 q (quaternions x, y, z, w)."""
    w = abs(float(np.dot(q_rest, q)))
    return float(np.degrees(2.0 * np.arccos(min(1.0, w))))


def _meshes(stage: Usd.Stage, frames: list[int]) -> dict:
    out = {}
    cache = UsdSkel.Cache()
    for prim in stage.Traverse():
        if not prim.IsA(UsdSkel.Root):
            continue
        cache.Populate(UsdSkel.Root(prim), Usd.PrimDefaultPredicate)
        for binding in cache.ComputeSkelBindings(UsdSkel.Root(prim), Usd.PrimDefaultPredicate):
            anim = cache.GetSkelQuery(binding.GetSkeleton()).GetAnimQuery()
            for query in binding.GetSkinningTargets():
                order = [str(t) for t in (query.GetBlendShapeOrder() or [])]
                if not order or not anim:
                    continue
                mapper = query.GetBlendShapeMapper()
                weights = []
                for frame in frames:
                    w = anim.ComputeBlendShapeWeights(Usd.TimeCode(frame))
                    w = mapper.Remap(w) if mapper else w
                    weights.append([round(float(v), 6) for v in w])
                out[str(query.GetPrim().GetPath())] = {"tokens": order, "weights": weights}
    return out


def _joints(stage: Usd.Stage, frames: list[int]) -> dict:
    out = {}
    for prim in stage.Traverse():
        if not prim.IsA(UsdSkel.Skeleton):
            continue
        skel = UsdSkel.Skeleton(prim)
        source = UsdSkel.BindingAPI(prim).GetAnimationSourceRel().GetTargets()
        anim = UsdSkel.Animation(stage.GetPrimAtPath(source[0])) if source else None
        if not anim or not anim.GetRotationsAttr().HasAuthoredValue():
            continue
        names = [str(j) for j in skel.GetJointsAttr().Get()]
        rest = skel.GetRestTransformsAttr().Get()
        for j, name in enumerate(anim.GetJointsAttr().Get()):
            m = rest[names.index(str(name))]
            r = m.ExtractRotationQuat()
            q_rest = np.array([*r.GetImaginary(), r.GetReal()])
            angles = []
            for frame in frames:
                q = anim.GetRotationsAttr().Get(Usd.TimeCode(frame))[j]
                angles.append(round(_angle_deg(q_rest, np.array([*q.GetImaginary(),
                                                                 q.GetReal()])), 4))
            out[str(name)] = angles
    return out


def _render_frames(shot: Path) -> dict | None:
    from diviseme.measure.mouth import measure_stage

    try:
        m = measure_stage(shot)
    except Exception as exc:  # a shot without landmarks: no render check
        print(f"interop: {shot}: no render check ({exc})", file=sys.stderr)
        return None
    opened = [f for f in m.frames if f.phoneme in OPEN]
    closed = [f for f in m.frames if f.phoneme in BILABIAL]
    if not opened or not closed:
        return None
    wide = max(opened, key=lambda f: f.aperture_mm)
    shut = min(closed, key=lambda f: f.aperture_mm)
    stage = Usd.Stage.Open(str(shot))
    from diviseme.usd.schema import read_landmarks

    marks = read_landmarks(stage.GetPrimAtPath(m.mesh))
    return {"open": {"frame": wide.frame, "phoneme": wide.phoneme,
                     "aperture_mm": round(wide.aperture_mm, 3)},
            "bilabial": {"frame": shut.frame, "phoneme": shut.phoneme,
                         "aperture_mm": round(shut.aperture_mm, 3)},
            "mesh": m.mesh, "landmarks": {n: marks[n] for n in (
                "upperLipCenter", "lowerLipCenter", "mouthCornerLeft", "mouthCornerRight",
                "chin")}}


def expected(shot: Path) -> dict:
    stage = Usd.Stage.Open(str(shot))
    start, end = int(stage.GetStartTimeCode()), int(stage.GetEndTimeCode())
    frames = list(range(start, end + 1))
    return {"shot": str(shot.resolve()), "start": start, "end": end,
            "fps": stage.GetTimeCodesPerSecond(), "frames": frames,
            "meshes": _meshes(stage, frames), "joints": _joints(stage, frames),
            "render": _render_frames(shot)}


def _ict_shot(out: Path) -> Path | None:
    if not ICT.is_file():
        print(f"interop: {ICT} not found; the ICT-FaceKit shot is left out", file=sys.stderr)
        return None
    cli = [str(Path(sys.executable).parent / "diviseme")]
    head = out / "ict" / "ict.landmarks.usda"
    subprocess.run(cli + ["head", "landmarks", str(ICT), "--mapping", "arkit", "-o", str(head),
                          "-q"], check=True, stdout=subprocess.DEVNULL)
    shot = out / "ict" / "shot.usda"
    subprocess.run(cli + ["generate", str(REPO / "sample_stages/shots/all-visemes/input.json"),
                          "--head", str(head), "--mapping", "arkit", "-o", str(shot), "-q"],
                   check=True)
    return shot


def _baked_head(out: Path) -> Path | None:
    """ICT-FaceKit's head with the arkit mapping baked in (diviseme head bake --flatten)."""
    if not ICT.is_file():
        return None
    cli = [str(Path(sys.executable).parent / "diviseme")]
    landmarks = out / "ict-baked" / "ict.landmarks.usda"
    landmarks.parent.mkdir(parents=True, exist_ok=True)
    subprocess.run(cli + ["head", "landmarks", str(ICT), "--mapping", "arkit", "-o",
                          str(landmarks), "-q"], check=True, stdout=subprocess.DEVNULL)
    baked = out / "ict-baked" / "head.usdc"
    subprocess.run(cli + ["head", "bake", str(landmarks), "--mapping", "arkit", "-o", str(baked),
                          "--flatten", "-q"], check=True)
    return baked


def head_expected(head: Path) -> dict:
    """What Blender must import from a head asset: each mesh's shape keys and material, the
    skeleton's joints and the distances between their bind positions."""
    from pxr import UsdGeom, UsdShade

    stage = Usd.Stage.Open(str(head))
    metres = UsdGeom.GetStageMetersPerUnit(stage)
    meshes = {}
    for prim in stage.Traverse():
        if not prim.IsA(UsdGeom.Mesh):
            continue
        tokens = UsdSkel.BindingAPI(prim).GetBlendShapesAttr().Get()
        material = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial()[0]
        meshes[str(prim.GetPath())] = {
            "shape_keys": [str(t) for t in tokens or []],
            "material": material.GetPrim().GetName() if material else None}
    skel = next(UsdSkel.Skeleton(p) for p in stage.Traverse() if p.IsA(UsdSkel.Skeleton))
    joints = [str(j) for j in skel.GetJointsAttr().Get()]
    # in the skeleton's own space, as Blender's armature keeps them (the Xforms above the
    # skeleton, ICT's cm-to-m scale and Z-up turn, go on objects of their own)
    at = np.array([list(m.ExtractTranslation()) for m in skel.GetBindTransformsAttr().Get()])
    gaps = np.linalg.norm(at[:, None] - at[None], axis=2)
    return {"head": str(head.resolve()), "meshes": meshes, "joints": joints,
            "metres_per_unit": metres, "bind_gaps": np.round(gaps, 7).tolist()}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("-o", "--output", default="out/interop", help="folder for the expectations")
    args = p.parse_args(argv)
    out = Path(args.output)
    shots = {s.parent.name: s for s in sorted((REPO / "sample_stages/shots").glob("*/shot.usda"))}
    ict = _ict_shot(out)
    if ict is not None:
        shots["ict-parts"] = ict
    for name, shot in shots.items():
        target = out / name / "expected.json"
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text(json.dumps(expected(shot)))
        print(f"interop: {name}: expectations in {target}")
    baked = _baked_head(out)
    if baked is not None:
        target = baked.parent / "head.json"
        target.write_text(json.dumps(head_expected(baked)))
        print(f"interop: ict-baked: the baked head's expectations in {target}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
