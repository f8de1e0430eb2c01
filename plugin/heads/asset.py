"""Authors a UsdSkel head asset (skeleton, meshes, blendshapes, landmarks) from numpy parts."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, UsdShade, UsdSkel, Vt

from ..atomic import atomic_path
from ..errors import StageError
from ..measure.skinning import smooth_normals
from ..usd.schema import MOUTH_PART_LANDMARKS, REQUIRED_LANDMARKS
from .geometry import MeshData

__all__ = ["JOINTS", "ShapeInfo", "Skinning", "define_head", "export_stage", "rounded"]

JOINTS = ["root", "root/neck", "root/neck/head", "root/neck/head/jaw"]
LANDMARKS = [*REQUIRED_LANDMARKS, *MOUTH_PART_LANDMARKS]


@dataclass
class ShapeInfo:
    """One blendshape: its AU metadata and sparse offsets per mesh."""

    name: str
    index: int
    description: str
    group: str
    offsets: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)


@dataclass
class Skinning:
    """Joint influences of one mesh: (N, k) joint indices and weights, or one rigid joint."""

    indices: np.ndarray
    weights: np.ndarray
    rigid: bool = False


def rounded(values: np.ndarray, places: int = 3) -> np.ndarray:
    """Round so the .usda text stays short and identical run to run (-0.0 folded to 0)."""
    out = np.round(np.asarray(values, dtype=np.float64), places)
    out[out == 0] = 0.0
    return out


def _vec3(values: np.ndarray) -> Vt.Vec3fArray:
    return Vt.Vec3fArray.FromNumpy(rounded(values).astype(np.float32))


def _define_skeleton(stage: Usd.Stage, joints: dict[str, np.ndarray]) -> UsdSkel.Skeleton:
    skel = UsdSkel.Skeleton.Define(stage, "/Head/Skel")
    skel.CreateJointsAttr(Vt.TokenArray(JOINTS))
    names = ["root", "neck", "head", "jaw"]
    world = [Gf.Matrix4d(1).SetTranslate(Gf.Vec3d(*map(float, joints[n]))) for n in names]
    local = [world[0]] + [
        Gf.Matrix4d(1).SetTranslate(Gf.Vec3d(*map(float, joints[names[i]] - joints[names[i - 1]])))
        for i in range(1, 4)
    ]
    skel.CreateBindTransformsAttr(Vt.Matrix4dArray(world))
    skel.CreateRestTransformsAttr(Vt.Matrix4dArray(local))
    UsdSkel.BindingAPI.Apply(skel.GetPrim())
    return skel


def _material(
    stage: Usd.Stage,
    name: str,
    colour,
    roughness: float,
    texture: str | None = None,
    metallic: float = 0.0,
    ior: float = 1.5,
) -> UsdShade.Material:
    """A UsdPreviewSurface (metallic workflow: ``ior`` sets how much it reflects head-on)."""
    mat = UsdShade.Material.Define(stage, f"/Head/Looks/{name}")
    shader = UsdShade.Shader.Define(stage, f"/Head/Looks/{name}/PreviewSurface")
    shader.CreateIdAttr("UsdPreviewSurface")
    shader.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(roughness)
    shader.CreateInput("metallic", Sdf.ValueTypeNames.Float).Set(metallic)
    shader.CreateInput("ior", Sdf.ValueTypeNames.Float).Set(ior)
    colour_in = shader.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f)
    colour_in.Set(Gf.Vec3f(*colour))
    if texture:
        reader = UsdShade.Shader.Define(stage, f"/Head/Looks/{name}/StReader")
        reader.CreateIdAttr("UsdPrimvarReader_float2")
        reader.CreateInput("varname", Sdf.ValueTypeNames.String).Set("st")
        tex = UsdShade.Shader.Define(stage, f"/Head/Looks/{name}/{name}Texture")
        tex.CreateIdAttr("UsdUVTexture")
        tex.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(Sdf.AssetPath(texture))
        tex.CreateInput("sourceColorSpace", Sdf.ValueTypeNames.Token).Set("sRGB")
        tex.CreateInput("wrapS", Sdf.ValueTypeNames.Token).Set("clamp")
        tex.CreateInput("wrapT", Sdf.ValueTypeNames.Token).Set("clamp")
        tex.CreateInput("st", Sdf.ValueTypeNames.Float2).ConnectToSource(
            reader.ConnectableAPI(), "result"
        )
        tex.CreateOutput("rgb", Sdf.ValueTypeNames.Float3)
        colour_in.ConnectToSource(tex.ConnectableAPI(), "rgb")
    mat.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")
    return mat


def _define_mesh(
    stage: Usd.Stage, part: MeshData, skel: UsdSkel.Skeleton, skin: Skinning, extent: np.ndarray
) -> UsdGeom.Mesh:
    mesh = UsdGeom.Mesh.Define(stage, f"/Head/Geom/{part.name}")
    mesh.CreatePointsAttr(_vec3(part.points))
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(part.counts.astype(np.int32)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(part.indices.astype(np.int32)))
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    normals = smooth_normals(part.points, part.triangles())
    seam = part.tags.get("seam")
    if seam is not None:  # the grid's wrap-around columns share one normal
        avg = normals[seam[:, 0]] + normals[seam[:, 1]]
        avg /= np.maximum(np.linalg.norm(avg, axis=1), 1e-12)[:, None]
        normals[seam[:, 0]] = normals[seam[:, 1]] = avg
    mesh.CreateNormalsAttr(_vec3(normals))
    mesh.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
    mesh.CreateExtentAttr(
        Vt.Vec3fArray([Gf.Vec3f(*map(float, extent[0])), Gf.Vec3f(*map(float, extent[1]))])
    )
    if part.st is not None and part.st_face_varying:  # indexed: each distinct value once
        values, key = np.unique(rounded(part.st, 4), axis=0, return_inverse=True)
        pv = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar(
            "st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.faceVarying
        )
        pv.Set(Vt.Vec2fArray.FromNumpy(values.astype(np.float32)))
        pv.SetIndices(Vt.IntArray.FromNumpy(key.ravel().astype(np.int32)))
    elif part.st is not None:
        pv = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar(
            "st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.vertex
        )
        pv.Set(Vt.Vec2fArray.FromNumpy(rounded(part.st, 4).astype(np.float32)))
    binding = UsdSkel.BindingAPI.Apply(mesh.GetPrim())
    binding.CreateSkeletonRel().SetTargets([skel.GetPath()])
    binding.CreateGeomBindTransformAttr(Gf.Matrix4d(1))
    size = 1 if skin.rigid else skin.indices.shape[1]
    binding.CreateJointIndicesPrimvar(skin.rigid, size).Set(
        Vt.IntArray.FromNumpy(skin.indices.reshape(-1).astype(np.int32))
    )
    binding.CreateJointWeightsPrimvar(skin.rigid, size).Set(
        Vt.FloatArray.FromNumpy(rounded(skin.weights.reshape(-1), 4).astype(np.float32))
    )
    return mesh


def define_head(
    stage: Usd.Stage,
    parts: dict[str, MeshData],
    skins: dict[str, Skinning],
    shapes: list[ShapeInfo],
    joints: dict[str, np.ndarray],
    looks: dict[str, tuple] | None = None,
    subset_looks: dict[str, dict[str, str]] | None = None,
) -> Usd.Prim:
    """Author /Head (SkelRoot, Skel, Geom, Looks) on ``stage``; no animation opinions."""
    from functools import partial

    from ..usd import schema

    # The head is written before anything needs the schema registry: author unchecked.
    apply_action_unit = partial(schema.apply_action_unit, checked=False)
    apply_landmarks = partial(schema.apply_landmarks, checked=False)

    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 0.01)
    root = UsdSkel.Root.Define(stage, "/Head")
    stage.SetDefaultPrim(root.GetPrim())
    Usd.ModelAPI(root.GetPrim()).SetKind("component")
    skel = _define_skeleton(stage, joints)
    UsdGeom.Scope.Define(stage, "/Head/Geom")
    lo_all, hi_all = [], []
    materials = {}
    if looks:
        UsdGeom.Scope.Define(stage, "/Head/Looks")
        for name, spec in looks.items():
            materials[name] = _material(stage, name, *spec)
    for name, part in parts.items():
        moved = [part.points] + [
            part.points[idx] + off
            for sh in shapes
            for idx, off in [sh.offsets.get(name, (None, None))]
            if idx is not None
        ]
        # The mesh's extent is exactly its rest points' (as stored: validators recompute it);
        # the bounds its shapes sweep go into the model's extentsHint below.
        rest = rounded(part.points).astype(np.float32)
        extent = np.stack([rest.min(0), rest.max(0)])
        allp = np.concatenate(moved)
        lo_all.append(np.floor(allp.min(0) * 1e3) / 1e3)
        hi_all.append(np.ceil(allp.max(0) * 1e3) / 1e3)
        mesh = _define_mesh(stage, part, skel, skins[name], extent)
        if name in materials:
            UsdShade.MaterialBindingAPI.Apply(mesh.GetPrim()).Bind(materials[name])
        for subset, look in (subset_looks or {}).get(name, {}).items():
            faces = part.subsets[subset]
            gs = UsdGeom.Subset.Define(stage, mesh.GetPath().AppendChild(subset))
            gs.CreateElementTypeAttr(UsdGeom.Tokens.face)
            gs.CreateFamilyNameAttr(UsdShade.Tokens.materialBind)
            gs.CreateIndicesAttr(Vt.IntArray.FromNumpy(faces.astype(np.int32)))
            UsdShade.MaterialBindingAPI.Apply(gs.GetPrim()).Bind(materials[look])
        if subset_looks and name in subset_looks:
            UsdGeom.Subset.SetFamilyType(
                mesh, UsdShade.Tokens.materialBind, UsdGeom.Tokens.partition
            )
        _bind_shapes(stage, mesh, name, shapes, apply_action_unit)
        names = [n for n in LANDMARKS if f"landmark:{n}" in part.tags]
        if names:
            apply_landmarks(
                mesh.GetPrim(), names, [int(part.tags[f"landmark:{n}"][0]) for n in names]
            )
    UsdGeom.ModelAPI(root.GetPrim()).SetExtentsHint(
        Vt.Vec3fArray(
            [Gf.Vec3f(*map(float, np.min(lo_all, 0))), Gf.Vec3f(*map(float, np.max(hi_all, 0)))]
        )
    )
    return root.GetPrim()


def _bind_shapes(stage, mesh, part_name, shapes, apply_action_unit) -> None:
    names, targets = [], []
    for sh in shapes:
        if part_name != "Face" and part_name not in sh.offsets:
            continue
        idx, off = sh.offsets.get(part_name, (np.zeros(0, np.int64), np.zeros((0, 3))))
        bs = UsdSkel.BlendShape.Define(stage, mesh.GetPath().AppendChild(sh.name))
        bs.CreateOffsetsAttr(_vec3(off))
        bs.CreatePointIndicesAttr(Vt.IntArray.FromNumpy(np.asarray(idx, dtype=np.int32)))
        apply_action_unit(bs.GetPrim(), sh.index, sh.name, sh.description, sh.group)
        names.append(sh.name)
        targets.append(bs.GetPath())
    if names:
        binding = UsdSkel.BindingAPI(mesh.GetPrim())
        binding.CreateBlendShapesAttr(Vt.TokenArray(names))
        binding.CreateBlendShapeTargetsRel().SetTargets(targets)


def export_stage(stage: Usd.Stage, path: str | Path) -> Path:
    """Export the stage's root layer atomically (format from the extension)."""
    path = Path(path)
    if path.suffix not in (".usda", ".usdc", ".usd"):
        raise StageError(f"output must end in .usda, .usdc or .usd, not {path.suffix!r}", str(path))
    with atomic_path(path) as tmp:
        if not stage.GetRootLayer().Export(str(tmp)):
            raise StageError("USD could not write the layer", str(path))
    return path
