"""Material opacity in the browser page's glTF: BLEND below 1, MASK at opacityThreshold,
an opacity texture's channel in the base colour's alpha."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import OpenImageIO as oiio
from pxr import Gf, Sdf, Usd, UsdShade

from diviseme.web.gltf_buffer import GltfDocument
from diviseme.web.gltf_materials import MaterialTable


def _image(path: Path, pixels: np.ndarray) -> Path:
    out = oiio.ImageOutput.create(str(path))
    out.open(str(path), oiio.ImageSpec(pixels.shape[1], pixels.shape[0], pixels.shape[2],
                                       oiio.UINT8))
    out.write_image(pixels.astype(np.float32))
    out.close()
    return path


def _material(stage, name: str, colour=None, alpha=None, output="a", **inputs):
    material = UsdShade.Material.Define(stage, f"/Looks/{name}")
    shader = UsdShade.Shader.Define(stage, f"/Looks/{name}/Surface")
    shader.CreateIdAttr("UsdPreviewSurface")
    shader.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(0.5, 0.4, 0.3))
    for key, value in inputs.items():
        shader.CreateInput(key, Sdf.ValueTypeNames.Float).Set(value)
    for input_name, file, out in (("diffuseColor", colour, "rgb"), ("opacity", alpha, output)):
        if file is None:
            continue
        tex = UsdShade.Shader.Define(stage, f"/Looks/{name}/{input_name}Texture")
        tex.CreateIdAttr("UsdUVTexture")
        tex.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(str(file))
        kind = Sdf.ValueTypeNames.Color3f if out == "rgb" else Sdf.ValueTypeNames.Float
        shader.CreateInput(input_name, kind).ConnectToSource(tex.ConnectableAPI(), out)
    material.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")
    return material


def _exported(doc: GltfDocument, table: MaterialTable, material) -> dict:
    index = table(material)
    return doc.json["materials"][index]


def _png_pixels(doc: GltfDocument, material: dict) -> np.ndarray:
    texture = doc.json["textures"][material["pbrMetallicRoughness"]["baseColorTexture"]["index"]]
    view = doc.json["bufferViews"][doc.json["images"][texture["source"]]["bufferView"]]
    data = b"".join(doc._chunks)[view["byteOffset"]:view["byteOffset"] + view["byteLength"]]
    path = Path(doc.json["asset"]["generator"]) / "back.png"  # the test's folder
    path.write_bytes(data)
    config = oiio.ImageSpec()
    config.attribute("oiio:UnassociatedAlpha", 1)  # the colour as stored, not times alpha
    buf = oiio.ImageBuf(str(path), 0, 0, config)
    return np.asarray(buf.get_pixels(oiio.FLOAT))


def test_opacity_below_one_blends_and_a_threshold_cuts_out(tmp_path):
    stage = Usd.Stage.CreateInMemory()
    doc = GltfDocument(str(tmp_path))
    table = MaterialTable(doc)
    solid = _exported(doc, table, _material(stage, "Solid"))
    glass = _exported(doc, table, _material(stage, "Glass", opacity=0.3))
    lashes = _exported(doc, table, _material(stage, "Lashes", opacity=0.4, opacityThreshold=0.5))
    assert "alphaMode" not in solid  # OPAQUE, glTF's default
    assert glass["alphaMode"] == "BLEND"
    assert glass["pbrMetallicRoughness"]["baseColorFactor"][3] == np.float32(0.3).item()
    assert lashes["alphaMode"] == "MASK" and lashes["alphaCutoff"] == 0.5
    assert lashes["pbrMetallicRoughness"]["baseColorFactor"][3] == np.float32(0.4).item()


def test_an_opacity_texture_rides_in_the_base_colour_alpha(tmp_path):
    colour = np.zeros((4, 4, 3))
    colour[..., 0] = 255  # red
    alpha = np.zeros((4, 4, 4))
    alpha[:, :2, 3] = 255  # left half there
    alpha[:, 2:, 1] = 255  # the green channel is another map: it must not be read
    stage = Usd.Stage.CreateInMemory()
    doc = GltfDocument(str(tmp_path))
    table = MaterialTable(doc)
    hair = _exported(doc, table, _material(
        stage, "Hair", colour=_image(tmp_path / "colour.png", colour),
        alpha=_image(tmp_path / "alpha.png", alpha), opacityThreshold=0.5))
    assert hair["alphaMode"] == "MASK"
    assert hair["pbrMetallicRoughness"]["baseColorFactor"][3] == 1.0  # the texture carries it
    pixels = _png_pixels(doc, hair)
    assert pixels.shape == (4, 4, 4)
    np.testing.assert_allclose(pixels[..., 0], 1.0)  # the colour texture's red
    np.testing.assert_allclose(pixels[:, :2, 3], 1.0)
    np.testing.assert_allclose(pixels[:, 2:, 3], 0.0)


def test_an_opacity_texture_without_a_colour_texture_is_white_with_its_alpha(tmp_path):
    alpha = np.zeros((2, 2, 1))
    alpha[0, 0, 0] = 255
    stage = Usd.Stage.CreateInMemory()
    doc = GltfDocument(str(tmp_path))
    card = _exported(doc, MaterialTable(doc), _material(
        stage, "Card", alpha=_image(tmp_path / "grey.png", alpha), output="r"))
    assert card["alphaMode"] == "BLEND"
    pixels = _png_pixels(doc, card)
    np.testing.assert_allclose(pixels[..., :3], 1.0)
    np.testing.assert_allclose(pixels[..., 3], [[1.0, 0.0], [0.0, 0.0]])
