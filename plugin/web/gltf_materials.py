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
        threshold = float(_input_value(shader, "opacityThreshold", 0.0))
        pbr = {"metallicFactor": float(np.clip(_input_value(shader, "metallic", 0.0), 0, 1)),
               "roughnessFactor": float(np.clip(_input_value(shader, "roughness", 0.5), 0, 1))}
        texture = _texture_of(shader, "diffuseColor")
        alpha = _texture_of(shader, "opacity")  # glTF reads opacity from the colour's alpha
        if texture is not None or alpha is not None:
            channel = _source_output(shader, "opacity") if alpha is not None else None
            pbr["baseColorTexture"] = {"index": self._texture(texture, alpha, channel)}
        if texture is not None:
            scale = _input_value(texture, "scale", (1.0, 1.0, 1.0, 1.0))
            color = [float(c) for c in scale][:3]
        if alpha is not None:
            opacity = 1.0  # the texture's alpha carries it
        pbr["baseColorFactor"] = [float(np.clip(c, 0, 1)) for c in color] + [float(np.clip(opacity, 0, 1))]
        item["pbrMetallicRoughness"] = pbr
        if threshold > 0:  # UsdPreviewSurface's cut-out: there at the threshold, gone below
            item["alphaMode"] = "MASK"
            item["alphaCutoff"] = float(np.clip(threshold, 0, 1))
        elif opacity < 1.0 or alpha is not None:
            item["alphaMode"] = "BLEND"
        emissive = [float(np.clip(c, 0, 1)) for c in _input_value(shader, "emissiveColor", (0, 0, 0))]
        if any(emissive):
            item["emissiveFactor"] = emissive
        for name in ("normal", "roughness", "metallic", "occlusion"):
            if _texture_of(shader, name) is not None:
                self.notes.append(f"{shader.GetPath()}: the {name} texture is not exported")
        return item

    def _texture(self, texture: UsdShade.Shader | None, alpha: UsdShade.Shader | None = None,
                 channel: str | None = None) -> int:
        """The glTF texture of a colour texture, an opacity texture's ``channel`` put in its
        alpha (over white where there is no colour texture), or both."""
        path = _texture_file(texture) if texture is not None else ""
        alpha_path = _texture_file(alpha) if alpha is not None else ""
        key = f"{path}|{alpha_path}:{channel}" if alpha is not None else path
        if key not in self._images:
            if alpha is None:
                data = _png_bytes(path, str(texture.GetPath()))
            else:
                data = _png_with_alpha(path, alpha_path, channel or "a", str(alpha.GetPath()))
            self._images[key] = self.doc.add("images", {
                "bufferView": self.doc.view(data), "mimeType": "image/png",
                "name": Path(path or alpha_path).stem})
        sampled = texture if texture is not None else alpha
        wrap_s = _WRAP.get(str(_input_value(sampled, "wrapS", "repeat")), 10497)
        wrap_t = _WRAP.get(str(_input_value(sampled, "wrapT", "repeat")), 10497)
        sampler = self.doc.add("samplers", {"magFilter": 9729, "minFilter": 9987,
                                            "wrapS": wrap_s, "wrapT": wrap_t})
        return self.doc.add("textures", {"source": self._images[key], "sampler": sampler})


def _source_output(shader: UsdShade.Shader, name: str) -> str:
    """The output of the texture feeding ``shader``'s input ``name`` (r, g, b, a, rgb)."""
    return str(shader.GetInput(name).GetConnectedSource()[1])


def _texture_file(texture: UsdShade.Shader) -> str:
    asset = _input_value(texture, "file", None)
    path = (asset.resolvedPath or "") if asset is not None else ""
    if not path or not Path(path).is_file():
        raise StageError(f"texture {asset.path if asset is not None else '(none)'!r} cannot be "
                         "found; give the head its texture files", str(texture.GetPath()))
    return path


_CHANNELS = {"r": 0, "g": 1, "b": 2, "a": 3}


def _png_with_alpha(colour: str, alpha: str, channel: str, where: str) -> bytes:
    """RGBA PNG bytes: RGB from ``colour`` (white when empty), A from ``alpha``'s ``channel``
    (an image without alpha is opaque), resized to the colour texture's size."""
    source = oiio.ImageBuf(alpha)
    if source.has_error:
        raise StageError(f"texture {alpha} cannot be read: {source.geterror()}", where)
    index = _CHANNELS.get(channel, 3)
    if index < source.nchannels:
        plane = oiio.ImageBufAlgo.channels(source, (index,))
    else:
        plane = oiio.ImageBufAlgo.channels(source, (1.0 if index == 3 else 0,))
    if colour:
        base = oiio.ImageBuf(colour)
        if base.has_error:
            raise StageError(f"texture {colour} cannot be read: {base.geterror()}", where)
        order = (0, 0, 0) if base.nchannels < 3 else (0, 1, 2)
        base = oiio.ImageBufAlgo.channels(base, order)
        spec = base.spec()
        if (plane.spec().width, plane.spec().height) != (spec.width, spec.height):
            plane = oiio.ImageBufAlgo.resize(plane, roi=oiio.ROI(0, spec.width, 0, spec.height))
    else:
        spec = plane.spec()
        base = oiio.ImageBuf(oiio.ImageSpec(spec.width, spec.height, 3, oiio.FLOAT))
        oiio.ImageBufAlgo.fill(base, (1.0, 1.0, 1.0))
    rgba = oiio.ImageBufAlgo.channel_append(base, plane)
    # straight (unassociated) colour, as glTF reads it: where the alpha is 0 the colour stays
    rgba.specmod().attribute("oiio:UnassociatedAlpha", 1)
    with tempfile.TemporaryDirectory(prefix="diviseme-tex-") as folder:
        target = Path(folder) / "texture.png"
        if not rgba.write(str(target), "uint8") or not target.is_file():
            raise StageError(f"texture {alpha} cannot be written as PNG: {rgba.geterror()}", where)
        return target.read_bytes()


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
