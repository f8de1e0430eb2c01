"""UsdPreviewSurface materials as glTF metallic-roughness materials, textures re-encoded by OpenImageIO."""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
from pxr import UsdShade

from ..errors import StageError
from .gltf_buffer import GltfDocument

__all__ = ["MaterialTable"]

_WRAP = {"repeat": 10497, "mirror": 33648, "clamp": 33071, "black": 33071}


def _input_value(shader: UsdShade.Shader, name: str, default):
    item = shader.GetInput(name)
    value = item.Get() if item else None
    return default if value is None else value


def _texture_of(shader: UsdShade.Shader, name: str) -> UsdShade.Shader | None:
    """The UsdUVTexture connected to ``shader``'s input ``name``, if any."""
    item = shader.GetInput(name)
    if not item or not item.HasConnectedSource():
        return None
    source = item.GetConnectedSource()[0]
    upstream = UsdShade.Shader(source.GetPrim())
    return upstream if upstream and upstream.GetIdAttr().Get() == "UsdUVTexture" else None


class MaterialTable:
    """glTF materials for the USD materials a head binds, each added once."""

    def __init__(self, doc: GltfDocument):
        self.doc = doc
        self._index: dict[str, int] = {}
        self._images: dict[str, int] = {}
        self.notes: list[str] = []

    def __call__(self, material: UsdShade.Material | None) -> int | None:
        if material is None:
            return None
        key = str(material.GetPath())
        if key not in self._index:
            self._index[key] = self.doc.add("materials", self._material(material))
        return self._index[key]

    def _material(self, material: UsdShade.Material) -> dict:
        # USD viewers and the Mitsuba render show both sides of a mesh (Storm culls none by default)
        item = {"name": material.GetPrim().GetName(), "doubleSided": True}
        shader = material.ComputeSurfaceSource()[0]
        if not shader or shader.GetIdAttr().Get() != "UsdPreviewSurface":
            self.notes.append(f"{material.GetPath()}: no UsdPreviewSurface; exported as grey")
            item["pbrMetallicRoughness"] = {"baseColorFactor": [0.5, 0.5, 0.5, 1.0]}
            return item
        color = [float(c) for c in _input_value(shader, "diffuseColor", (0.18, 0.18, 0.18))]
        opacity = float(_input_value(shader, "opacity", 1.0))
        pbr = {"metallicFactor": float(np.clip(_input_value(shader, "metallic", 0.0), 0, 1)),
               "roughnessFactor": float(np.clip(_input_value(shader, "roughness", 0.5), 0, 1))}
        texture = _texture_of(shader, "diffuseColor")
        if texture is not None:
            pbr["baseColorTexture"] = {"index": self._texture(texture)}
            scale = _input_value(texture, "scale", (1.0, 1.0, 1.0, 1.0))
            color = [float(c) for c in scale][:3]
        pbr["baseColorFactor"] = [float(np.clip(c, 0, 1)) for c in color] + [float(np.clip(opacity, 0, 1))]
        item["pbrMetallicRoughness"] = pbr
        if opacity < 1.0:
            item["alphaMode"] = "BLEND"
        emissive = [float(np.clip(c, 0, 1)) for c in _input_value(shader, "emissiveColor", (0, 0, 0))]
        if any(emissive):
            item["emissiveFactor"] = emissive
        for name in ("normal", "roughness", "metallic", "occlusion"):
            if _texture_of(shader, name) is not None:
                self.notes.append(f"{shader.GetPath()}: the {name} texture is not exported")
        return item

    def _texture(self, texture: UsdShade.Shader) -> int:
        asset = _input_value(texture, "file", None)
        path = (asset.resolvedPath or "") if asset is not None else ""
        if not path or not Path(path).is_file():
            raise StageError(f"texture {asset.path if asset is not None else '(none)'!r} cannot be "
                             "found; give the head its texture files", str(texture.GetPath()))
        if path not in self._images:
            self._images[path] = self.doc.add("images", {
                "bufferView": self.doc.view(_png_bytes(path, str(texture.GetPath()))),
                "mimeType": "image/png", "name": Path(path).stem})
        wrap_s = _WRAP.get(str(_input_value(texture, "wrapS", "repeat")), 10497)
        wrap_t = _WRAP.get(str(_input_value(texture, "wrapT", "repeat")), 10497)
        sampler = self.doc.add("samplers", {"magFilter": 9729, "minFilter": 9987,
                                            "wrapS": wrap_s, "wrapT": wrap_t})
        return self.doc.add("textures", {"source": self._images[path], "sampler": sampler})


def _png_bytes(path: str, where: str) -> bytes:
    """The image at ``path`` as 8-bit PNG bytes (RGB or RGBA), through OpenImageIO."""
    buf = oiio.ImageBuf(path)
    if buf.has_error:
        raise StageError(f"texture {path} cannot be read: {buf.geterror()}", where)
    channels = min(buf.nchannels, 4)
    if channels in (1, 2):  # grey (and alpha) to RGB(A) so the base colour reads it alike
        order = (0, 0, 0) if channels == 1 else (0, 0, 0, 1)
        buf = oiio.ImageBufAlgo.channels(buf, order)
    elif buf.nchannels > 4:
        buf = oiio.ImageBufAlgo.channels(buf, (0, 1, 2, 3))
    with tempfile.TemporaryDirectory(prefix="diviseme-tex-") as folder:
        target = Path(folder) / "texture.png"
        if not buf.write(str(target), "uint8") or not target.is_file():
            raise StageError(f"texture {path} cannot be written as PNG: {buf.geterror()}", where)
        return target.read_bytes()
