"""A full-body character built from the ICT-FaceKit head: the head on a neck joint under a body.

The five ICT meshes keep their Blender export (metres, Z up under a rotate and scale 100)
and sit on a skeleton root -> spine -> neck -> head -> jaw, beside a torso-and-legs mesh
skinned to root and spine. As some exporters write it, the points are authored where the
head kit was modelled (the face near the origin) and the skeleton's rest pose stands the
character up: posed, the feet are on the floor and the face is 1.6 m above where its
unskinned points lie. Variants make the heads that cannot speak:

- ``no_jaw``: no jaw joint and no jaw-open shape (jawOpen, jawOpen2, jawOpen3 dropped);
- ``missing_jaw_joint``: the lower teeth are skinned to the jaw through the Teeth mesh's own
  joint order, but the skeleton lost its jaw joint;
- ``unbound_face``: the face mesh has no skel:skeleton (and no skin weights).

Run as ``python tests/full_body_head.py OUTDIR [--variant V] [--landmarks]``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, UsdShade, UsdSkel, Vt

sys.path.insert(0, str(Path(__file__).resolve().parent))

from ict_heads import HAND_LANDMARKS  # noqa: E402

#: ICT-FaceKit's five-mesh export in the shared test data beside the repository
ICT_PARTS = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "heads" / \
    "ict-facekit" / "ict-arkit-parts.usdc"
VARIANTS = ("full", "no_jaw", "missing_jaw_joint", "unbound_face")
JOINTS = ["root", "root/spine", "root/spine/neck", "root/spine/neck/head",
          "root/spine/neck/head/jaw"]
ROOT = "/Character"
RIG = ROOT + "/Armature"
SKELETON = RIG + "/Armature"
FACE = RIG + "/Face/Face"
TEETH = RIG + "/Teeth/Teeth"
BODY = RIG + "/Body/Body"
#: how far the rest pose lifts the skeleton above its bind pose (metres, the skeleton's up)
LIFT_M = 1.6
JAW_SHAPES = ("jawOpen", "jawOpen2", "jawOpen3")

#: the torso's rings in world cm (Y up, face +Z), bind pose: (height, half width, half depth)
TORSO = [(-16.0, 5.5, 5.5), (-18.5, 11.0, 8.0), (-21.0, 20.0, 10.0), (-30.0, 21.0, 11.0),
         (-45.0, 17.0, 11.0), (-60.0, 15.0, 10.0), (-75.0, 17.0, 11.0), (-82.0, 16.0, 10.0)]
#: each leg: centre x (cm) and its rings (height, radius)
LEGS = [(x, [(-80.0, 7.5), (-120.0, 6.0), (-158.0, 4.5), (-160.0, 2.0)]) for x in (-9.0, 9.0)]
SEGMENTS = 24
SPINE_FROM_CM = -45.0  # torso rings at or above this height follow the spine joint


def _local(world_cm: np.ndarray) -> np.ndarray:
    """World cm (Y up) -> the export's local metres (Z up, face -Y) under /Character."""
    w = np.asarray(world_cm, dtype=np.float64)
    return np.stack([w[..., 0], -w[..., 2], w[..., 1]], axis=-1) / 100.0


def _tube(rings, centre_x: float, centre_z: float) -> tuple[np.ndarray, list[int], list[int]]:
    """Points (world cm), face counts and indices of a closed tube through elliptic rings."""
    angles = np.linspace(0.0, 2 * np.pi, SEGMENTS, endpoint=False)
    points = []
    for ring in rings:
        y, rx, rz = (ring[0], ring[1], ring[2]) if len(ring) == 3 else (ring[0], ring[1], ring[1])
        points += [(centre_x + rx * np.cos(a), y, centre_z + rz * np.sin(a)) for a in angles]
    counts, indices = [], []
    for r in range(len(rings) - 1):
        for s in range(SEGMENTS):
            a, b = r * SEGMENTS + s, r * SEGMENTS + (s + 1) % SEGMENTS
            counts.append(4)
            indices += [a, a + SEGMENTS, b + SEGMENTS, b]
    last = (len(rings) - 1) * SEGMENTS
    counts += [SEGMENTS, SEGMENTS]
    indices += list(range(SEGMENTS)) + [last + s for s in reversed(range(SEGMENTS))]
    return np.array(points), counts, indices


def _body() -> tuple[np.ndarray, list[int], list[int], np.ndarray]:
    """The torso and both legs as one mesh; each point's joint (0 root, 1 spine)."""
    parts = [(_tube(TORSO, 0.0, -2.0), [ring[0] for ring in TORSO], True)]
    parts += [(_tube(rings, x, -2.0), [ring[0] for ring in rings], False) for x, rings in LEGS]
    points, counts, indices, joints = [], [], [], []
    for (pts, c, idx), heights, torso in parts:
        base = sum(len(p) for p in points)
        points.append(pts)
        counts += c
        indices += [i + base for i in idx]
        joints += [1 if torso and h >= SPINE_FROM_CM else 0
                   for h in heights for _ in range(SEGMENTS)]
    return np.concatenate(points), counts, indices, np.array(joints, dtype=np.int32)


def _bind_transforms(ict: list[Gf.Matrix4d]) -> list[Gf.Matrix4d]:
    """Skeleton-space bind matrices: ICT's root rotation at the hips and the spine, then
    ICT's neck, head and jaw."""
    def at(height_cm: float) -> Gf.Matrix4d:
        m = Gf.Matrix4d(ict[0])
        m.SetTranslateOnly(Gf.Vec3d(*_local([0.0, height_cm, -2.0])))
        return m

    return [at(-80.0), at(-45.0), ict[1], ict[2], ict[3]]


def _rest_transforms(bind: list[Gf.Matrix4d], parents: list[int]) -> list[Gf.Matrix4d]:
    """Each joint's bind pose relative to its parent, the root lifted by LIFT_M."""
    out = []
    for i, m in enumerate(bind):
        local = m if parents[i] < 0 else m * bind[parents[i]].GetInverse()
        if parents[i] < 0:
            local = local * Gf.Matrix4d().SetTranslate(Gf.Vec3d(0.0, 0.0, LIFT_M))
        out.append(local)
    return out


def _drop_shapes(stage: Usd.Stage, names: tuple[str, ...]) -> None:
    gone = []
    for prim in [p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)]:
        binding = UsdSkel.BindingAPI(prim)
        tokens = binding.GetBlendShapesAttr().Get() if binding.GetBlendShapesAttr() else None
        if not tokens:
            continue
        targets = binding.GetBlendShapeTargetsRel().GetTargets()
        keep = [(t, p) for t, p in zip(tokens, targets) if t not in names]
        binding.GetBlendShapesAttr().Set(Vt.TokenArray([t for t, _ in keep]))
        binding.GetBlendShapeTargetsRel().SetTargets([p for _, p in keep])
        gone += [path for token, path in zip(tokens, targets) if token in names]
    for path in gone:
        stage.RemovePrim(path)
    anim = stage.GetPrimAtPath(SKELETON + "/Anim")
    if anim:
        anim = UsdSkel.Animation(anim)
        order = list(anim.GetBlendShapesAttr().Get() or [])
        kept = [i for i, t in enumerate(order) if t not in names]
        anim.GetBlendShapesAttr().Set(Vt.TokenArray([order[i] for i in kept]))
        weights = anim.GetBlendShapeWeightsAttr().Get()
        if weights is not None and len(weights) == len(order):
            anim.GetBlendShapeWeightsAttr().Set(Vt.FloatArray([weights[i] for i in kept]))


def _add_body(stage: Usd.Stage) -> None:
    points, counts, indices, joints = _body()
    UsdGeom.Xform.Define(stage, BODY.rsplit("/", 1)[0])
    mesh = UsdGeom.Mesh.Define(stage, BODY)
    local = _local(points)
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(local.astype(np.float32)))
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray(counts))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray(indices))
    mesh.CreateSubdivisionSchemeAttr("none")
    mesh.CreateExtentAttr(Vt.Vec3fArray([Gf.Vec3f(*local.min(0)), Gf.Vec3f(*local.max(0))]))
    binding = UsdSkel.BindingAPI.Apply(mesh.GetPrim())
    binding.CreateSkeletonRel().SetTargets([Sdf.Path(SKELETON)])
    binding.CreateJointIndicesPrimvar(False, 1).Set(Vt.IntArray(joints.tolist()))
    binding.CreateJointWeightsPrimvar(False, 1).Set(Vt.FloatArray([1.0] * len(joints)))
    binding.CreateGeomBindTransformAttr(Gf.Matrix4d(1.0))
    material = UsdShade.Material.Define(stage, ROOT + "/_materials/M_Body")
    shader = UsdShade.Shader.Define(stage, ROOT + "/_materials/M_Body/Principled_BSDF")
    shader.CreateIdAttr("UsdPreviewSurface")
    shader.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(0.16, 0.22, 0.34))
    shader.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(0.8)
    material.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")
    UsdShade.MaterialBindingAPI.Apply(mesh.GetPrim()).Bind(material)


def build_full_body(out_dir: str | Path, ict_parts: str | Path, variant: str = "full",
                    landmarks: bool = False, name: str = "full_body.usdc") -> Path:
    """Write the full-body character (``variant`` of VARIANTS) into ``out_dir``; its path."""
    if variant not in VARIANTS:
        raise ValueError(f"variant must be one of {', '.join(VARIANTS)}")
    out = Path(out_dir) / name
    out.parent.mkdir(parents=True, exist_ok=True)
    source = Sdf.Layer.FindOrOpen(str(ict_parts))
    layer = Sdf.Layer.CreateAnonymous(out.suffix)
    Sdf.CopySpec(source, "/root", layer, ROOT)
    layer.defaultPrim = ROOT.lstrip("/")
    layer.pseudoRoot.SetInfo("upAxis", "Y")
    layer.pseudoRoot.SetInfo("metersPerUnit", 0.01)
    stage = Usd.Stage.Open(layer)
    skeleton = UsdSkel.Skeleton(stage.GetPrimAtPath(SKELETON))
    bind = _bind_transforms(list(skeleton.GetBindTransformsAttr().Get()))
    parents = [-1, 0, 1, 2, 3]
    rest = _rest_transforms(bind, parents)
    keep = len(JOINTS) if variant == "full" or variant == "unbound_face" else len(JOINTS) - 1
    skeleton.GetJointsAttr().Set(Vt.TokenArray(JOINTS[:keep]))
    skeleton.GetBindTransformsAttr().Set(Vt.Matrix4dArray(bind[:keep]))
    skeleton.GetRestTransformsAttr().Set(Vt.Matrix4dArray(rest[:keep]))
    for attr in ("jointNames", "primvars:blender:bone_lengths"):
        skeleton.GetPrim().RemoveProperty(attr)
    for prim in stage.Traverse():  # every head mesh follows the head joint, now fourth
        if prim.IsA(UsdGeom.Mesh):
            pv = UsdSkel.BindingAPI(prim).GetJointIndicesPrimvar()
            pv.Set(Vt.IntArray([3] * len(pv.Get())))
    if variant == "no_jaw":
        _drop_shapes(stage, JAW_SHAPES)
    if variant == "missing_jaw_joint":
        teeth = UsdSkel.BindingAPI(stage.GetPrimAtPath(TEETH))
        points = np.asarray(UsdGeom.Mesh(teeth.GetPrim()).GetPointsAttr().Get())
        lower = points[:, 2] < float(_local([0.0, -3.5, 0.0])[2])  # below the bite
        teeth.CreateJointsAttr(Vt.TokenArray(JOINTS))  # its own order, still with the jaw
        teeth.GetJointIndicesPrimvar().Set(Vt.IntArray(np.where(lower, 4, 3).tolist()))
    _add_body(stage)
    if variant == "unbound_face":
        face = UsdSkel.BindingAPI(stage.GetPrimAtPath(FACE))
        for name in ("skel:skeleton", "primvars:skel:jointIndices", "primvars:skel:jointWeights",
                     "primvars:skel:geomBindTransform", "skel:animationSource"):
            face.GetPrim().RemoveProperty(name)
    if landmarks:
        from diviseme.usd import schema

        schema.apply_landmarks(stage.GetPrimAtPath(FACE), list(HAND_LANDMARKS),
                               list(HAND_LANDMARKS.values()))
    layer.Export(str(out))
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("outdir")
    parser.add_argument("--variant", choices=VARIANTS, default="full")
    parser.add_argument("--landmarks", action="store_true",
                        help="put the hand-picked landmarks on the face mesh")
    parser.add_argument("--ict", default=str(ICT_PARTS),
                        help="ICT-FaceKit's five-mesh export (default: %(default)s)")
    args = parser.parse_args(argv)
    print(build_full_body(args.outdir, args.ict, args.variant, args.landmarks))
    return 0


if __name__ == "__main__":
    sys.exit(main())
