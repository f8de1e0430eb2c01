"""Small UsdSkel heads made for the USD writer tests: ARKit names, AU names, broken ones."""

from __future__ import annotations

from pathlib import Path

from pxr import Gf, Sdf, Usd, UsdGeom, UsdSkel, Vt

import diviseme  # noqa: F401  (registers the schema before the stages below)
from diviseme.database import default_database
from diviseme.usd import schema

ARKIT_SHAPES = [
    "eyeBlinkLeft", "eyeLookDownLeft", "eyeLookInLeft", "eyeLookOutLeft", "eyeLookUpLeft",
    "eyeSquintLeft", "eyeWideLeft", "eyeBlinkRight", "eyeLookDownRight", "eyeLookInRight",
    "eyeLookOutRight", "eyeLookUpRight", "eyeSquintRight", "eyeWideRight", "jawForward",
    "jawLeft", "jawRight", "jawOpen", "mouthClose", "mouthFunnel", "mouthPucker", "mouthLeft",
    "mouthRight", "mouthSmileLeft", "mouthSmileRight", "mouthFrownLeft", "mouthFrownRight",
    "mouthDimpleLeft", "mouthDimpleRight", "mouthStretchLeft", "mouthStretchRight",
    "mouthRollLower", "mouthRollUpper", "mouthShrugLower", "mouthShrugUpper", "mouthPressLeft",
    "mouthPressRight", "mouthLowerDownLeft", "mouthLowerDownRight", "mouthUpperUpLeft",
    "mouthUpperUpRight", "browDownLeft", "browDownRight", "browInnerUp", "browOuterUpLeft",
    "browOuterUpRight", "cheekPuff", "cheekSquintLeft", "cheekSquintRight", "noseSneerLeft",
    "noseSneerRight", "tongueOut",
]

# Face points in cm (Y up, facing +Z). The two inner lip centres coincide at rest.
UL, LL, CL, CR, CHIN, NOSE, ULO, LLO, TOP = range(9)
POINTS = [(0, 0, 10), (0, 0, 10), (2.5, 0, 9.2), (-2.5, 0, 9.2), (0, -5, 9.5), (0, 4, 11.5),
          (0, 0.8, 10.2), (0, -0.8, 10.2), (0, 10, 9)]
TRIANGLES = [(UL, CL, ULO), (UL, ULO, CR), (LL, LLO, CL), (LL, CR, LLO), (CHIN, CL, LLO),
             (CHIN, LLO, CR), (NOSE, ULO, CL), (NOSE, CR, ULO), (TOP, NOSE, CL), (TOP, CR, NOSE)]
LANDMARKS = {"upperLipCenter": UL, "lowerLipCenter": LL, "mouthCornerLeft": CL,
             "mouthCornerRight": CR, "chin": CHIN, "noseTip": NOSE}

# Offsets (cm) at full weight; shapes not listed move nothing visible.
ARKIT_OFFSETS = {
    "jawOpen": {LL: (0, -2.2, -0.2), LLO: (0, -2.2, -0.2), CHIN: (0, -2.6, -0.4),
                CL: (0, -0.8, -0.1), CR: (0, -0.8, -0.1)},
    "mouthClose": {UL: (0, -0.3, 0), LL: (0, 0.3, 0)},
    "mouthFunnel": {UL: (0, 0.1, 0.5), LL: (0, -0.1, 0.5), ULO: (0, 0.2, 0.7),
                    LLO: (0, -0.2, 0.7), CL: (-0.7, 0, 0.4), CR: (0.7, 0, 0.4)},
    "mouthPucker": {UL: (0, 0, 0.8), LL: (0, 0, 0.8), ULO: (0, 0, 1.0), LLO: (0, 0, 1.0),
                    CL: (-1.0, 0, 0.5), CR: (1.0, 0, 0.5)},
    "mouthPressLeft": {UL: (0, 0, -0.05), LL: (0, 0, -0.05), CL: (0, 0, -0.05)},
    "mouthPressRight": {UL: (0, 0, -0.05), LL: (0, 0, -0.05), CR: (0, 0, -0.05)},
    "mouthRollUpper": {UL: (0, 0, -0.2), ULO: (0, -0.3, -0.3)},
    "mouthRollLower": {LL: (0, 0.05, -0.3), LLO: (0, 0.3, -0.4)},
    "mouthShrugLower": {LL: (0, 0.2, 0.1), LLO: (0, 0.3, 0.1), CHIN: (0, 0.2, 0)},
    "mouthShrugUpper": {UL: (0, 0.1, 0.1), ULO: (0, 0.2, 0.1)},
    "mouthUpperUpLeft": {UL: (0, 0.2, 0), ULO: (0, 0.25, 0)},
    "mouthUpperUpRight": {UL: (0, 0.2, 0), ULO: (0, 0.25, 0)},
    "mouthLowerDownLeft": {LL: (0, -0.2, 0), LLO: (0, -0.25, 0)},
    "mouthLowerDownRight": {LL: (0, -0.2, 0), LLO: (0, -0.25, 0)},
    "mouthStretchLeft": {CL: (0.6, -0.1, -0.1)},
    "mouthStretchRight": {CR: (-0.6, -0.1, -0.1)},
    "mouthSmileLeft": {CL: (0.4, 0.4, -0.1)},
    "mouthSmileRight": {CR: (-0.4, 0.4, -0.1)},
    "mouthFrownLeft": {CL: (0, -0.4, 0)},
    "mouthFrownRight": {CR: (0, -0.4, 0)},
    "mouthLeft": {UL: (0.5, 0, 0), LL: (0.5, 0, 0), CL: (0.5, 0, 0), CR: (0.5, 0, 0)},
    "mouthRight": {UL: (-0.5, 0, 0), LL: (-0.5, 0, 0), CL: (-0.5, 0, 0), CR: (-0.5, 0, 0)},
    "noseSneerLeft": {NOSE: (0, 0.1, 0)},
    "noseSneerRight": {NOSE: (0, 0.1, 0)},
}

IDENTITY = Gf.Matrix4d(1)


def skel_root_head(stage: Usd.Stage) -> UsdSkel.Skeleton:
    """Y up in centimetres, /Head a SkelRoot and the default prim, /Head/Skel one joint at rest."""
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 0.01)
    root = UsdSkel.Root.Define(stage, "/Head")
    stage.SetDefaultPrim(root.GetPrim())
    skel = UsdSkel.Skeleton.Define(stage, "/Head/Skel")
    skel.CreateJointsAttr(["root"])
    skel.CreateBindTransformsAttr(Vt.Matrix4dArray([IDENTITY]))
    skel.CreateRestTransformsAttr(Vt.Matrix4dArray([IDENTITY]))
    return skel


def bind_rigidly(mesh: UsdGeom.Mesh, skel: UsdSkel.Skeleton) -> UsdSkel.BindingAPI:
    """Bind every point of ``mesh`` to the skeleton's one joint (constant primvars)."""
    binding = UsdSkel.BindingAPI.Apply(mesh.GetPrim())
    binding.CreateSkeletonRel().SetTargets([skel.GetPath()])
    binding.CreateJointIndicesPrimvar(True, 1).Set([0])
    binding.CreateJointWeightsPrimvar(True, 1).Set([1.0])
    return binding


def au_blendshapes(stage: Usd.Stage, mesh: UsdGeom.Mesh, binding: UsdSkel.BindingAPI,
                   offset, point) -> None:
    """A BlendShape under ``mesh`` for each database AU, with DivisemeActionUnitAPI.

    AU number i (from 0) moves point ``point(i)`` by ``offset(i)``.
    """
    targets = []
    aus = default_database().action_units
    for i, au in enumerate(aus):
        shape = UsdSkel.BlendShape.Define(stage, mesh.GetPath().AppendChild(au.name))
        shape.CreateOffsetsAttr([Gf.Vec3f(*offset(i))])
        shape.CreatePointIndicesAttr([point(i)])
        schema.apply_action_unit(shape.GetPrim(), au.index, au.name, au.description, au.group)
        targets.append(shape.GetPath())
    binding.CreateBlendShapesAttr([au.name for au in aus])
    binding.CreateBlendShapeTargetsRel().SetTargets(targets)


def _shape(stage, mesh_path: Sdf.Path, prim_name: str, offsets: dict) -> UsdSkel.BlendShape:
    shape = UsdSkel.BlendShape.Define(stage, mesh_path.AppendChild(prim_name))
    if not offsets:
        offsets = {TOP: (0, 0, 0)}
    shape.CreatePointIndicesAttr(Vt.IntArray(list(offsets)))
    shape.CreateOffsetsAttr(Vt.Vec3fArray([Gf.Vec3f(*v) for v in offsets.values()]))
    return shape


def build_head(path: Path, shapes: dict[str, dict], *, prim_names: dict[str, str] | None = None,
               au_api: dict[str, str] | None = None, skel_root: bool = True,
               blendshapes: bool = True, landmarks: bool = True, skeleton: bool = True,
               jaw_translate: tuple | None = None) -> Path:
    """A one-mesh head at ``path``: ``shapes`` maps shape name -> {point: offset}.

    ``prim_names`` renames the BlendShape prims; ``au_api`` applies DivisemeActionUnitAPI
    (shape name -> AU name); ``jaw_translate`` moves the whole face by a skinned joint.
    """
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 0.01)
    root = (UsdSkel.Root if skel_root else UsdGeom.Xform).Define(stage, "/Head")
    stage.SetDefaultPrim(root.GetPrim())
    UsdGeom.Xform.Define(stage, "/Head/Geom")
    mesh = UsdGeom.Mesh.Define(stage, "/Head/Geom/Face")
    mesh.CreatePointsAttr(Vt.Vec3fArray([Gf.Vec3f(*p) for p in POINTS]))
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray([3] * len(TRIANGLES)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray([i for tri in TRIANGLES for i in tri]))
    mesh.CreateExtentAttr(Vt.Vec3fArray([Gf.Vec3f(-3, -6, 8), Gf.Vec3f(3, 11, 12)]))
    binding = UsdSkel.BindingAPI.Apply(mesh.GetPrim())
    if skeleton:
        skel = UsdSkel.Skeleton.Define(stage, "/Head/Skel")
        skel.CreateJointsAttr(["root", "root/jaw"])
        rest = [IDENTITY, IDENTITY]
        if jaw_translate is not None:
            rest = [IDENTITY, Gf.Matrix4d(1).SetTranslate(Gf.Vec3d(*jaw_translate))]
        skel.CreateBindTransformsAttr(Vt.Matrix4dArray([IDENTITY, IDENTITY]))
        skel.CreateRestTransformsAttr(Vt.Matrix4dArray(rest))
        binding.CreateSkeletonRel().SetTargets([skel.GetPath()])
        joint = 1 if jaw_translate is not None else 0
        binding.CreateJointIndicesPrimvar(False, 1).Set(Vt.IntArray([joint] * len(POINTS)))
        binding.CreateJointWeightsPrimvar(False, 1).Set(Vt.FloatArray([1.0] * len(POINTS)))
        binding.CreateGeomBindTransformAttr(IDENTITY)
    if blendshapes:
        prim_names = prim_names or {}
        targets = []
        for name, offsets in shapes.items():
            shape = _shape(stage, mesh.GetPath(), prim_names.get(name, name), offsets)
            targets.append(shape.GetPath())
            if au_api and name in au_api:
                schema.apply_action_unit(shape.GetPrim(), 1, au_api[name], "test shape")
        binding.CreateBlendShapesAttr(Vt.TokenArray(list(shapes)))
        binding.CreateBlendShapeTargetsRel().SetTargets(targets)
    if landmarks:
        schema.apply_landmarks(mesh.GetPrim(), list(LANDMARKS), list(LANDMARKS.values()))
    stage.GetRootLayer().Save()
    return path


def arkit_head(path: Path, **options) -> Path:
    """All 52 ARKit blendshapes, moving the lip landmarks roughly as ARKit's do."""
    return build_head(path, {name: ARKIT_OFFSETS.get(name, {}) for name in ARKIT_SHAPES},
                      **options)


def au_offsets() -> dict[str, dict]:
    """Shapes named after the database's AUs, each moving the lips in its own way."""
    open_jaw = {LL: (0, -2.0, 0), CHIN: (0, -1.2, 0)}  # the jaw drops the chin with the lip
    return {
        name: ({LL: (0, -0.2 * (i + 1), 0), UL: (0, 0.05 * i, 0.1 * (i % 3))}
               if i not in (1, 11) else {UL: (0, 0, 0.1 * i)})
        if name != "au09_jawOpenWide" else open_jaw
        for i, name in enumerate(default_database().au_names)
    }


def au_head(path: Path, **options) -> Path:
    """A head whose BlendShapes are named after the AUs."""
    return build_head(path, au_offsets(), **options)
