"""Material opacity in the Mitsuba render: blended below 1, cut out at opacityThreshold."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux, UsdShade

from diviseme.render.frames import FrameRenderer, Settings
from diviseme.render.variants import choose

pytestmark = pytest.mark.slow

W, H = 48, 36
RED, WHITE = (0.8, 0.05, 0.05), (0.9, 0.9, 0.9)


def _quad(stage, path: str, z: float, half: float, colour, **opacity) -> None:
    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.CreatePointsAttr([(-half, -half, z), (half, -half, z), (half, half, z), (-half, half, z)])
    mesh.CreateFaceVertexCountsAttr([4])
    mesh.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
    UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray,
                                            UsdGeom.Tokens.vertex).Set(
        [(0, 0), (1, 0), (1, 1), (0, 1)])
    material = UsdShade.Material.Define(stage, path + "Look")
    shader = UsdShade.Shader.Define(stage, path + "Look/Surface")
    shader.CreateIdAttr("UsdPreviewSurface")
    shader.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(*colour))
    if "opacity" in opacity:
        shader.CreateInput("opacity", Sdf.ValueTypeNames.Float).Set(opacity["opacity"])
    if "threshold" in opacity:
        shader.CreateInput("opacityThreshold", Sdf.ValueTypeNames.Float).Set(opacity["threshold"])
    if "texture" in opacity:
        tex = UsdShade.Shader.Define(stage, path + "Look/Alpha")
        tex.CreateIdAttr("UsdUVTexture")
        tex.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(str(opacity["texture"]))
        shader.CreateInput("opacity", Sdf.ValueTypeNames.Float).ConnectToSource(
            tex.ConnectableAPI(), "a")
    material.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")
    UsdShade.MaterialBindingAPI.Apply(mesh.GetPrim()).Bind(material)


def _stage(path: Path, **opacity) -> Path:
    """A white card in front of a red wall, seen straight on; the card's opacity as given."""
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, "Y")
    UsdGeom.SetStageMetersPerUnit(stage, 0.01)
    _quad(stage, "/Wall", -10.0, 40.0, RED)
    _quad(stage, "/Card", 0.0, 12.0, WHITE, **opacity)
    camera = UsdGeom.Camera.Define(stage, "/Camera")
    camera.AddTranslateOp().Set(Gf.Vec3d(0, 0, 60))
    camera.CreateFocalLengthAttr(50.0)
    camera.CreateHorizontalApertureAttr(36.0)
    camera.CreateVerticalApertureAttr(27.0)
    camera.CreateClippingRangeAttr(Gf.Vec2f(1, 1000))
    light = UsdLux.DistantLight.Define(stage, "/Sun")
    light.CreateIntensityAttr(3.0)
    stage.GetRootLayer().Save()
    return path


def _centre(tmp_path: Path, name: str, **opacity) -> np.ndarray:
    """Mean linear RGB of the image's central patch (the card's middle)."""
    stage = _stage(tmp_path / f"{name}.usda", **opacity)
    rgba = FrameRenderer(stage, Settings(W, H, 16, seed=1, threads=1), choose()).render(0)[0]["RGBA"]
    return rgba[H // 2 - 3:H // 2 + 3, W // 2 - 3:W // 2 + 3, :3].reshape(-1, 3).mean(0)


def _redness(rgb: np.ndarray) -> float:
    return float(rgb[0] / max(float(rgb[1]), 1e-6))


def test_an_opaque_card_hides_the_wall_and_a_transparent_one_shows_it(tmp_path):
    opaque = _centre(tmp_path, "opaque")
    clear = _centre(tmp_path, "clear", opacity=0.0)
    half = _centre(tmp_path, "half", opacity=0.5)
    assert _redness(opaque) < 1.3, opaque  # white: the wall is hidden
    assert _redness(clear) > 3.0, clear  # the wall's red, the card gone
    assert 1.3 < _redness(half) < _redness(clear), (half, clear)  # blended between


def test_an_opacity_threshold_cuts_the_card_out_or_keeps_it_whole(tmp_path):
    cut = _centre(tmp_path, "cut", opacity=0.4, threshold=0.5)
    kept = _centre(tmp_path, "kept", opacity=0.6, threshold=0.5)
    assert _redness(cut) > 3.0, cut  # below the threshold: not there at all
    assert _redness(kept) < 1.3, kept  # at or above it: fully opaque, not blended


def test_an_opacity_texture_cuts_out_where_its_alpha_is_below_the_threshold(tmp_path):
    import OpenImageIO as oiio

    alpha = np.zeros((8, 8, 4), np.float32)
    alpha[..., :3] = 1.0
    alpha[:, :4, 3] = 1.0  # the left half there, the right half cut away
    path = tmp_path / "alpha.png"
    out = oiio.ImageOutput.create(str(path))
    out.open(str(path), oiio.ImageSpec(8, 8, 4, oiio.UINT8))
    out.write_image(alpha)
    out.close()
    stage = _stage(tmp_path / "textured.usda", texture=path, threshold=0.5)
    rgba = FrameRenderer(stage, Settings(W, H, 16, seed=1, threads=1), choose()).render(0)[0]["RGBA"]
    row = rgba[H // 2 - 2:H // 2 + 2, :, :3].mean(0)
    left = row[W // 2 - 8:W // 2 - 3].mean(0)
    right = row[W // 2 + 3:W // 2 + 8].mean(0)
    assert _redness(left) < 1.3, left
    assert _redness(right) > 3.0, right


def test_a_geom_subset_renders_with_its_own_material(tmp_path):
    """The card's left face is a subset bound to a clear material, its right face the
    card's own opaque one (an eye's clear cornea on its white shell)."""
    stage = Usd.Stage.Open(str(_stage(tmp_path / "subset.usda")))
    card = UsdGeom.Mesh(stage.GetPrimAtPath("/Card"))
    card.GetPointsAttr().Set([(-12, -12, 0), (0, -12, 0), (0, 12, 0), (-12, 12, 0),
                              (12, -12, 0), (12, 12, 0)])
    card.GetFaceVertexCountsAttr().Set([4, 4])
    card.GetFaceVertexIndicesAttr().Set([0, 1, 2, 3, 1, 4, 5, 2])
    UsdGeom.PrimvarsAPI(card).GetPrimvar("st").Set([(0, 0), (0.5, 0), (0.5, 1), (0, 1),
                                                     (1, 0), (1, 1)])
    _quad(stage, "/Spare", -50.0, 1.0, WHITE, opacity=0.0)  # defines a clear look to bind
    clear = UsdShade.Material(stage.GetPrimAtPath("/SpareLook"))
    subset = UsdGeom.Subset.CreateGeomSubset(card, "left", UsdGeom.Tokens.face, [0],
                                             UsdShade.Tokens.materialBind)
    UsdShade.MaterialBindingAPI.Apply(subset.GetPrim()).Bind(clear)
    stage.GetRootLayer().Save()
    rgba = FrameRenderer(stage.GetRootLayer().realPath, Settings(W, H, 16, seed=1, threads=1),
                         choose()).render(0)[0]["RGBA"]
    row = rgba[H // 2 - 2:H // 2 + 2, :, :3].mean(0)
    assert _redness(row[W // 2 - 8:W // 2 - 3].mean(0)) > 3.0  # the clear subset: the wall
    assert _redness(row[W // 2 + 3:W // 2 + 8].mean(0)) < 1.3  # the rest: the white card
