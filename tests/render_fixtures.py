"""Small UsdSkel stages for the render tests: a ball head whose mouth opens and closes."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux, UsdShade, UsdSkel, Vt
from usd_test_heads import bind_rigidly, skel_root_head

FRAMES = {1001: 0.0, 1002: 1.0, 1003: 0.5, 1004: 0.0}  # jaw weight per frame


def _sphere(rings: int = 16, segments: int = 24, radius: float = 10.0):
    pts = [(0.0, radius, 0.0)]
    for r in range(1, rings):
        phi = math.pi * r / rings
        for s in range(segments):
            th = 2 * math.pi * s / segments
            pts.append((radius * math.sin(phi) * math.sin(th), radius * math.cos(phi),
                        radius * math.sin(phi) * math.cos(th)))
    pts.append((0.0, -radius, 0.0))
    counts, idx = [], []
    ring = lambda r, s: 1 + (r - 1) * segments + s % segments  # noqa: E731
    for s in range(segments):
        counts.append(3)
        idx += [0, ring(1, s), ring(1, s + 1)]
    for r in range(1, rings - 1):
        for s in range(segments):
            counts.append(4)
            idx += [ring(r, s), ring(r + 1, s), ring(r + 1, s + 1), ring(r, s + 1)]
    last = len(pts) - 1
    for s in range(segments):
        counts.append(3)
        idx += [ring(rings - 1, s), last, ring(rings - 1, s + 1)]
    return np.array(pts), counts, idx


def build_head_stage(path: Path, *, camera: bool = True, lights: bool = True,
                     texture: str | None = None, animated: bool = True) -> Path:
    """Write a shot-like stage: /Head SkelRoot with a face whose 'jawOpen' shape opens a mouth."""
    stage = Usd.Stage.CreateNew(str(path))
    stage.SetFramesPerSecond(24)
    stage.SetTimeCodesPerSecond(24)
    stage.SetStartTimeCode(1001)
    stage.SetEndTimeCode(1004)
    skel = skel_root_head(stage)
    UsdGeom.Scope.Define(stage, "/Head/Geom")
    pts, counts, idx = _sphere()
    face = UsdGeom.Mesh.Define(stage, "/Head/Geom/Face")
    face.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(pts.astype(np.float32)))
    face.CreateFaceVertexCountsAttr(counts)
    face.CreateFaceVertexIndicesAttr(idx)
    face.CreateSubdivisionSchemeAttr("none")
    uv = np.stack([np.arctan2(pts[:, 0], pts[:, 2]) / (2 * np.pi) + 0.5,
                   np.arccos(np.clip(pts[:, 1] / 10.0, -1, 1)) / np.pi], 1)
    st = UsdGeom.PrimvarsAPI(face).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray,
                                                 UsdGeom.Tokens.faceVarying)
    st.Set(Vt.Vec2fArray.FromNumpy(uv[np.array(idx)].astype(np.float32)))
    binding = bind_rigidly(face, skel)
    # jawOpen: points on the front, just below the equator, drop and sink inward.
    front = (pts[:, 2] > 6.0) & (pts[:, 1] < 0.5) & (pts[:, 1] > -6.0)
    sel = np.nonzero(front)[0]
    offsets = np.zeros((len(sel), 3))
    offsets[:, 1] = -3.0 * np.exp(-((pts[sel, 1] + 1.5) ** 2) / 6.0)
    offsets[:, 2] = -2.5 * np.exp(-((pts[sel, 1] + 1.5) ** 2) / 6.0)
    shape = UsdSkel.BlendShape.Define(stage, "/Head/Geom/Face/jawOpen")
    shape.CreateOffsetsAttr(Vt.Vec3fArray.FromNumpy(offsets.astype(np.float32)))
    shape.CreatePointIndicesAttr(Vt.IntArray(sel.tolist()))
    binding.CreateBlendShapesAttr(["jawOpen"])
    binding.CreateBlendShapeTargetsRel().SetTargets([shape.GetPath()])

    looks = UsdGeom.Scope.Define(stage, "/Head/Looks")
    mat = UsdShade.Material.Define(stage, "/Head/Looks/Skin")
    pbr = UsdShade.Shader.Define(stage, "/Head/Looks/Skin/PBR")
    pbr.CreateIdAttr("UsdPreviewSurface")
    pbr.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(0.6)
    diffuse = pbr.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f)
    diffuse.Set(Gf.Vec3f(0.8, 0.55, 0.45))
    if texture is not None:
        tex = UsdShade.Shader.Define(stage, "/Head/Looks/Skin/Tex")
        tex.CreateIdAttr("UsdUVTexture")
        tex.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(texture)
        tex.CreateInput("sourceColorSpace", Sdf.ValueTypeNames.Token).Set("sRGB")
        tex.CreateInput("fallback", Sdf.ValueTypeNames.Float4).Set(Gf.Vec4f(0.7, 0.5, 0.4, 1))
        reader = UsdShade.Shader.Define(stage, "/Head/Looks/Skin/St")
        reader.CreateIdAttr("UsdPrimvarReader_float2")
        reader.CreateInput("varname", Sdf.ValueTypeNames.Token).Set("st")
        tex.CreateInput("st", Sdf.ValueTypeNames.Float2).ConnectToSource(
            reader.ConnectableAPI(), "result")
        diffuse.ConnectToSource(tex.ConnectableAPI(), "rgb")
    mat.CreateSurfaceOutput().ConnectToSource(pbr.ConnectableAPI(), "surface")
    UsdShade.MaterialBindingAPI.Apply(face.GetPrim()).Bind(mat)
    _ = looks

    # A dark inner mouth so that an open mouth reads as a hole.
    cavity = UsdGeom.Mesh.Define(stage, "/Head/Geom/MouthCavity")
    cpts, ccounts, cidx = _sphere(6, 8, 6.0)
    cavity.CreatePointsAttr(Vt.Vec3fArray.FromNumpy((cpts + (0, -1.5, 1.5)).astype(np.float32)))
    cavity.CreateFaceVertexCountsAttr(ccounts)
    cavity.CreateFaceVertexIndicesAttr(cidx)
    UsdGeom.PrimvarsAPI(cavity).CreatePrimvar(
        "displayColor", Sdf.ValueTypeNames.Color3fArray, UsdGeom.Tokens.constant).Set(
        Vt.Vec3fArray([Gf.Vec3f(0.05, 0.01, 0.01)]))

    if animated:
        anim = UsdSkel.Animation.Define(stage, "/Head/Skel/SpeechAnim")
        anim.CreateBlendShapesAttr(["jawOpen"])
        weights = anim.CreateBlendShapeWeightsAttr()
        for frame, w in FRAMES.items():
            weights.Set(Vt.FloatArray([w]), frame)
        UsdSkel.BindingAPI.Apply(skel.GetPrim()).CreateAnimationSourceRel().SetTargets(
            [anim.GetPath()])
        anim.GetPrim().CreateAttribute("diviseme:speech:phonemes",
                                       Sdf.ValueTypeNames.TokenArray).Set(["p", "A:", "m"])
        anim.GetPrim().CreateAttribute("diviseme:speech:starts",
                                       Sdf.ValueTypeNames.DoubleArray).Set([0.0, 1 / 24, 2 / 24])
        anim.GetPrim().CreateAttribute("diviseme:speech:ends",
                                       Sdf.ValueTypeNames.DoubleArray).Set([1 / 24, 2 / 24, 4 / 24])
    if camera:
        cam = UsdGeom.Camera.Define(stage, "/Camera")
        UsdGeom.Xformable(cam).AddTranslateOp().Set(Gf.Vec3d(0, 0, 45))
        cam.CreateFocalLengthAttr(50.0)
        cam.CreateHorizontalApertureAttr(36.0)
        cam.CreateClippingRangeAttr(Gf.Vec2f(1, 1000))
    if lights:
        key = UsdLux.RectLight.Define(stage, "/Lights/Key")
        key.CreateWidthAttr(20.0)
        key.CreateHeightAttr(20.0)
        key.CreateIntensityAttr(8.0)
        xf = UsdGeom.Xformable(key)
        xf.AddTranslateOp().Set(Gf.Vec3d(20, 20, 40))
        xf.AddRotateXYZOp().Set(Gf.Vec3f(-25, 25, 0))
        UsdLux.DomeLight.Define(stage, "/Lights/Env").CreateIntensityAttr(0.15)
    stage.GetRootLayer().Save()
    return path


def assert_same_render(got: np.ndarray, want: np.ndarray, rounding: float = 0.0) -> None:
    """Two renders of one frame (RGBA): the same coverage, and the same colour to within
    ``rounding``, or else the same picture within sampling noise. The renderer now and then
    draws a second noise pattern for the same frame (docs/render-review.md: the primary hits,
    depth, normals and albedo stay bit-identical, the bounces differ), so a beauty compared
    across runs is either equal or a second unbiased estimate of the same picture."""
    assert np.array_equal(got[..., 3], want[..., 3]), "coverage (alpha) differs"
    rgb = np.abs(got[..., :3].astype(np.float64) - want[..., :3])
    if rgb.max() <= rounding:
        return
    covered = want[..., 3] > 0
    assert rgb[covered].mean() < 0.06, rgb[covered].mean()  # measured second pattern: 0.039
    mean_shift = (got[..., :3].astype(np.float64) - want[..., :3])[covered].mean()
    assert abs(mean_shift) < 0.01, mean_shift  # measured: 0.0024
    assert rgb.max() < 0.5, rgb.max()  # measured: 0.17


def assert_same_layers(got: dict, want: dict) -> None:
    """Every EXR layer of two renders of one frame: the beauty (RGBA, raw) as
    ``assert_same_render`` allows, every other layer bit-identical."""
    assert set(got) == set(want), (sorted(got), sorted(want))
    for name, pixels in want.items():
        if name in ("RGBA", "raw"):
            assert_same_render(got[name], pixels)
        else:
            assert np.array_equal(got[name], pixels), name


def assert_matches_golden(got: np.ndarray, golden: np.ndarray) -> None:
    """A render (RGBA) against its golden image, in any variant and any noise pattern: the
    coverage and the colour averaged over 4x4 pixel cells within what another seed's samples
    give. Another seed, another variant or the renderer's second noise pattern
    (docs/render-review.md) draws other samples, so a pixel-exact comparison fails on some
    machines and not others. Measured at 8 spp with five seeds: cell colour 0.011-0.017,
    coverage 0.0035-0.0062 (mean absolute differences); the living-head golden against the
    upright head, which it must refuse: 0.034-0.039 and 0.029-0.031."""
    assert got.shape == golden.shape, (got.shape, golden.shape)
    coverage = np.abs(got[..., 3].astype(np.float64) - golden[..., 3]).mean()
    assert coverage < 0.012, f"coverage differs from the golden's: mean {coverage:.4f}"

    def cells(rgba: np.ndarray) -> np.ndarray:
        h, w = rgba.shape[0] // 4 * 4, rgba.shape[1] // 4 * 4
        return rgba[:h, :w].astype(np.float64).reshape(h // 4, 4, w // 4, 4, -1).mean((1, 3))

    colour = np.abs(cells(got) - cells(golden)).max(axis=2).mean()
    assert colour < 0.025, f"colour differs from the golden's: mean {colour:.4f} over 4x4 cells"
