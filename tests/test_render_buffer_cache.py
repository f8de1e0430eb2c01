"""Render buffers kept between renders: the same arrays as a fresh read, found again only for
the same files, never for a layer without a file or with unsaved edits."""

from __future__ import annotations

import os

import numpy as np
import pytest
from pxr import Sdf, Usd, UsdGeom, UsdShade

from diviseme.render import buffer_cache
from diviseme.render.geometry import read_mesh, read_mesh_cached
from diviseme.render.materials import _cached_linear, _read_linear

T = Usd.TimeCode(1001)


@pytest.fixture(autouse=True)
def cache_here(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    monkeypatch.delenv("DIVISEME_RENDER_CACHE", raising=False)
    return tmp_path / "cache" / "diviseme" / "render-buffers"


def _quad_strip(path, quads: int = 3, st: bool = True) -> Usd.Stage:
    """A strip of quads with face-varying UVs (a seam splits the render vertices)."""
    stage = Usd.Stage.CreateNew(str(path))
    mesh = UsdGeom.Mesh.Define(stage, "/Strip")
    points = [(x, y, 0.0) for x in range(quads + 1) for y in (0, 1)]
    mesh.CreatePointsAttr(points)
    mesh.CreateFaceVertexCountsAttr([4] * quads)
    mesh.CreateFaceVertexIndicesAttr([i for q in range(quads)
                                      for i in (2 * q, 2 * q + 2, 2 * q + 3, 2 * q + 1)])
    if st:
        pv = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray,
                                                     UsdGeom.Tokens.faceVarying)
        pv.Set([(u, v) for q in range(quads) for u, v in ((0, 0), (1, 0), (1, 1), (0, 1))])
    stage.GetRootLayer().Save()
    return stage


def _same(a, b) -> None:
    assert a.path == b.path and a.n_points == b.n_points
    for name in ("triangles", "point_triangles", "corner_point", "uvs"):
        x, y = getattr(a, name), getattr(b, name)
        assert (x is None) == (y is None), name
        if x is not None:
            assert x.dtype == y.dtype and np.array_equal(x, y), name


def test_when_a_saved_mesh_is_read_again_then_the_cache_gives_the_same_arrays(tmp_path,
                                                                              cache_here):
    stage = _quad_strip(tmp_path / "strip.usda")
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/Strip"))
    fresh = read_mesh(mesh, T)
    first = read_mesh_cached(mesh, T)
    assert len(list(cache_here.glob("*.npz"))) == 1
    second = read_mesh_cached(mesh, T)
    _same(first, fresh)
    _same(second, fresh)
    assert len(second.triangles) == 6 and len(second.corner_point) == 12  # 3 quads, UV seams


def test_a_binary_usdc_head_is_cached_like_an_ascii_one(tmp_path, cache_here):
    _quad_strip(tmp_path / "strip.usda")
    Sdf.Layer.FindOrOpen(str(tmp_path / "strip.usda")).Export(str(tmp_path / "strip.usdc"))
    stage = Usd.Stage.Open(str(tmp_path / "strip.usdc"))
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/Strip"))
    assert buffer_cache.mesh_key(mesh.GetPrim(), 1001.0) is not None
    read_mesh_cached(mesh, T)
    _same(read_mesh_cached(mesh, T), read_mesh(mesh, T))
    assert len(list(cache_here.glob("*.npz"))) == 1


def test_when_the_file_changes_then_the_new_topology_is_read_not_the_old(tmp_path, cache_here):
    path = tmp_path / "strip.usda"
    stage = _quad_strip(path, quads=3)
    read_mesh_cached(UsdGeom.Mesh(stage.GetPrimAtPath("/Strip")), T)
    del stage
    Sdf.Layer.Find(str(path)) and Sdf.Layer.Find(str(path)).Clear()
    os.unlink(path)
    stage = _quad_strip(path, quads=5)
    st = os.stat(path)
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))  # even within one tick
    got = read_mesh_cached(UsdGeom.Mesh(stage.GetPrimAtPath("/Strip")), T)
    assert len(got.triangles) == 10
    assert len(list(cache_here.glob("*.npz"))) == 2


def test_a_mesh_of_an_anonymous_or_edited_layer_is_never_cached(tmp_path, cache_here):
    anon = Usd.Stage.CreateInMemory()
    mesh = UsdGeom.Mesh.Define(anon, "/M")
    mesh.CreatePointsAttr([(0, 0, 0), (1, 0, 0), (0, 1, 0)])
    mesh.CreateFaceVertexCountsAttr([3])
    mesh.CreateFaceVertexIndicesAttr([0, 1, 2])
    assert buffer_cache.mesh_key(mesh.GetPrim(), 1001.0) is None
    assert len(read_mesh_cached(mesh, T).triangles) == 1
    saved = _quad_strip(tmp_path / "strip.usda")
    strip = UsdGeom.Mesh(saved.GetPrimAtPath("/Strip"))
    strip.GetFaceVertexCountsAttr().Set([4, 4])  # unsaved: the file says three quads
    strip.GetFaceVertexIndicesAttr().Set([0, 2, 3, 1, 2, 4, 5, 3])
    assert buffer_cache.mesh_key(strip.GetPrim(), 1001.0) is None
    assert len(read_mesh_cached(strip, T).triangles) == 4
    assert not cache_here.exists() or not list(cache_here.glob("*.npz"))


def test_when_the_cache_is_turned_off_nothing_is_written(tmp_path, cache_here, monkeypatch):
    monkeypatch.setenv("DIVISEME_RENDER_CACHE", "0")
    stage = _quad_strip(tmp_path / "strip.usda")
    read_mesh_cached(UsdGeom.Mesh(stage.GetPrimAtPath("/Strip")), T)
    assert not cache_here.exists()


def test_a_texture_decoded_once_is_read_back_with_the_same_linear_pixels(tmp_path, cache_here):
    import mitsuba as mi
    import OpenImageIO as oiio

    mi.set_variant("scalar_rgb")
    pixels = (np.arange(8 * 4 * 3, dtype=np.uint8).reshape(4, 8, 3) * 2).astype(np.uint8)
    png = tmp_path / "skin.png"
    out = oiio.ImageOutput.create(str(png))
    out.open(str(png), oiio.ImageSpec(8, 4, 3, oiio.UINT8))
    out.write_image(pixels)
    out.close()
    stage = Usd.Stage.CreateInMemory()
    tex = UsdShade.Shader.Define(stage, "/Tex")
    tex.CreateInput("scale", Sdf.ValueTypeNames.Float4).Set((0.5, 1.0, 1.0, 1.0))
    want = _read_linear(str(png), "sRGB", tex, Usd.TimeCode.Default())
    assert want.shape == (4, 8, 3)
    assert 0.0 < want[..., 1].max() < pixels[..., 1].max() / 255 - 0.2  # decoded to linear
    first = np.array(_cached_linear(str(png), "sRGB", tex, Usd.TimeCode.Default()))
    again = np.array(_cached_linear(str(png), "sRGB", tex, Usd.TimeCode.Default()))
    assert len(list(cache_here.glob("*.npz"))) == 1
    assert np.array_equal(first, want) and np.array_equal(again, want)
    # another scale is another entry, not the first one's pixels
    tex.GetInput("scale").Set((1.0, 1.0, 1.0, 1.0))
    other = np.array(_cached_linear(str(png), "sRGB", tex, Usd.TimeCode.Default()))
    assert len(list(cache_here.glob("*.npz"))) == 2
    assert np.allclose(other[..., 0], 2 * want[..., 0])


def test_each_variant_of_a_mesh_is_its_own_entry(tmp_path, cache_here):
    path = tmp_path / "variants.usda"
    stage = Usd.Stage.CreateNew(str(path))
    root = stage.DefinePrim("/Root", "Xform")
    shapes = root.GetVariantSets().AddVariantSet("shape")
    for name, n in (("one", 1), ("two", 2)):
        shapes.AddVariant(name)
        shapes.SetVariantSelection(name)
        with shapes.GetVariantEditContext():
            mesh = UsdGeom.Mesh.Define(stage, "/Root/M")
            mesh.CreatePointsAttr([(0, 0, 0), (1, 0, 0), (0, 1, 0), (1, 1, 0)])
            mesh.CreateFaceVertexCountsAttr([3] * n)
            mesh.CreateFaceVertexIndicesAttr([0, 1, 2, 1, 3, 2][:3 * n])
    shapes.SetVariantSelection("one")
    stage.GetRootLayer().Save()
    stage = Usd.Stage.Open(str(path))
    first = read_mesh_cached(UsdGeom.Mesh(stage.GetPrimAtPath("/Root/M")), T)
    stage.SetEditTarget(stage.GetSessionLayer())  # the file stays as it is
    stage.GetPrimAtPath("/Root").GetVariantSets().GetVariantSet("shape").SetVariantSelection("two")
    second = read_mesh_cached(UsdGeom.Mesh(stage.GetPrimAtPath("/Root/M")), T)
    assert (len(first.triangles), len(second.triangles)) == (1, 2)
    assert len(list(cache_here.glob("*.npz"))) == 2
