"""UsdPreviewSurface materials as Mitsuba principled BSDFs, textures read through OpenImageIO.

Opacity follows UsdPreviewSurface: with ``opacityThreshold`` 0 an ``opacity`` below 1 (a
value or a texture's channel) lets that share of light through (Mitsuba's mask, stochastic
alpha blending); with a threshold above 0 the surface is cut out, fully there where the
opacity reaches the threshold and absent elsewhere (eyelashes and hair cards).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from pxr import Sdf, Usd, UsdGeom, UsdShade

from . import colour

GREY = (0.18, 0.18, 0.18)
_WRAP = {"repeat": "repeat", "mirror": "mirror", "clamp": "clamp", "black": "clamp"}


def _value(shader: UsdShade.Shader, name: str, time: Usd.TimeCode):
    inp = shader.GetInput(name)
    if not inp:
        return None
    attr = inp.GetAttr()
    return attr.Get(time) if attr.HasAuthoredValue() else None


def _source(shader: UsdShade.Shader, name: str) -> UsdShade.Shader | None:
    inp = shader.GetInput(name)
    if not inp or not inp.HasConnectedSource():
        return None
    sources = inp.GetConnectedSources()[0]
    return UsdShade.Shader(sources[0].source.GetPrim()) if sources else None


class MaterialLibrary:
    """Turns bound materials into BSDF dicts, caching textures by file and colour space."""

    def __init__(self, time: Usd.TimeCode, warn: Callable[[str], None]):
        self.time = time
        self.warn = warn
        self._textures: dict[tuple[str, str], object] = {}

    def bsdf_for(self, prim: Usd.Prim) -> dict:
        material, _ = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial()
        shader = None
        if material:
            shader = material.ComputeSurfaceSource()[0]
        if not shader or shader.GetIdAttr().Get() != "UsdPreviewSurface":
            return self._principled({"base_color": _rgb(self._display_color(prim))})
        t = self.time
        params: dict = {}
        flat = _value(shader, "diffuseColor", t)
        params["base_color"] = self._texture_or(shader, "diffuseColor", flat or GREY)
        rough = _value(shader, "roughness", t)
        params["roughness"] = float(rough) if rough is not None else 0.5
        metal = _value(shader, "metallic", t)
        if metal is not None:
            params["metallic"] = float(metal)
        coat = _value(shader, "clearcoat", t)
        if coat:
            params["clearcoat"] = float(coat)
            coat_rough = _value(shader, "clearcoatRoughness", t)
            params["clearcoat_gloss"] = 1.0 - float(coat_rough if coat_rough is not None else 0.01)
        ior = _value(shader, "ior", t)
        if ior is not None and float(ior) > 1.0:
            params["eta"] = float(ior)
        return with_opacity(self._principled(params), self._opacity(shader))

    def _opacity(self, shader: UsdShade.Shader):
        """None for an opaque surface, else a float or a texture dict of its opacity."""
        t = self.time
        threshold = float(_value(shader, "opacityThreshold", t) or 0.0)
        tex = _source(shader, "opacity")
        if tex is not None and tex.GetIdAttr().Get() == "UsdUVTexture":
            bitmap = self._opacity_texture(tex, shader, threshold)
            if bitmap is not None:
                wrap = str(_value(tex, "wrapS", t) or "repeat")
                return {"type": "bitmap", "bitmap": bitmap, "raw": True,
                        "wrap_mode": _WRAP.get(wrap, "repeat"),
                        "filter_type": "nearest" if threshold > 0 else "bilinear"}
        value = _value(shader, "opacity", t)
        opacity = float(np.clip(float(value), 0.0, 1.0)) if value is not None else 1.0
        if threshold > 0:
            opacity = 1.0 if opacity >= threshold else 0.0
        return None if opacity >= 1.0 else opacity

    def _opacity_texture(self, tex: UsdShade.Shader, shader: UsdShade.Shader, threshold: float):
        """The opacity channel the shader reads (its connection's output: a, r, g or b),
        scaled and biased, cut at ``threshold`` when above 0; None when unreadable."""
        asset = _value(tex, "file", self.time)
        if not isinstance(asset, Sdf.AssetPath) or not asset.path:
            return None
        path = asset.resolvedPath or asset.path
        output = shader.GetInput("opacity").GetConnectedSources()[0][0].sourceName
        key = (path, f"opacity:{output}:{threshold}")
        if key not in self._textures:
            self._textures[key] = _read_channel(path, output, tex, self.time, threshold)
        if self._textures[key] is None:
            self.warn(f"cannot read the opacity texture {path} (from {tex.GetPath()}); "
                      f"rendering {shader.GetPath()} with its opacity value")
        return self._textures[key]

    @staticmethod
    def _principled(params: dict) -> dict:
        # Two-sided so that inconsistently wound assets never render as black holes.
        return {"type": "twosided", "material": {"type": "principled", **params}}

    def _display_color(self, prim: Usd.Prim):
        primvar = UsdGeom.PrimvarsAPI(prim).GetPrimvar("displayColor")
        value = primvar.Get(self.time) if primvar and primvar.HasValue() else None
        return tuple(value[0]) if value is not None and len(value) else GREY

    def _texture_or(self, shader: UsdShade.Shader, name: str, flat) -> dict:
        tex = _source(shader, name)
        if tex is None or tex.GetIdAttr().Get() != "UsdUVTexture":
            return _rgb(flat)
        asset = _value(tex, "file", self.time)
        fallback = _value(tex, "fallback", self.time)
        flat = tuple(fallback)[:3] if fallback is not None else flat
        if not isinstance(asset, Sdf.AssetPath) or not asset.path:
            return _rgb(flat)
        path = asset.resolvedPath or asset.path
        space = str(_value(tex, "sourceColorSpace", self.time) or "auto")
        bitmap = self._load(path, space, tex)
        if bitmap is None:
            self.warn(f"cannot read texture {path} (from {tex.GetPath()}); "
                      f"rendering {shader.GetPath()} with flat colour {tuple(round(c, 3) for c in flat)}")
            return _rgb(flat)
        wrap = str(_value(tex, "wrapS", self.time) or "repeat")
        return {"type": "bitmap", "bitmap": bitmap, "raw": True,
                "wrap_mode": _WRAP.get(wrap, "repeat"), "filter_type": "bilinear"}

    def _load(self, path: str, space: str, tex: UsdShade.Shader):
        key = (path, space)
        if key not in self._textures:
            self._textures[key] = _cached_linear(path, space, tex, self.time)
        return self._textures[key]


#: the mesh attribute that carries primvars:diviseme:cavity to Mitsuba
CAVITY_ATTRIBUTE = "vertex_cavity"


def with_opacity(bsdf: dict, opacity) -> dict:
    """``bsdf`` seen through Mitsuba's mask where ``opacity`` (a float or texture) is not 1."""
    if opacity is None:
        return bsdf
    value = {"type": "rgb", "value": [opacity] * 3} if isinstance(opacity, float) else opacity
    return {"type": "mask", "opacity": value, "bsdf": bsdf}


def with_cavity(bsdf: dict) -> dict:
    """``bsdf`` scaled by the mesh's cavity (diviseme.heads.cavity): a blend with black
    weighted by the per-vertex term, so albedo and highlights both darken inside the mouth."""
    if bsdf.get("type") == "mask":  # the cavity darkens what is there; the mask stays outside
        return {**bsdf, "bsdf": with_cavity(bsdf["bsdf"])}
    black = {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.0, 0.0, 0.0]}}
    inner = bsdf["material"] if bsdf.get("type") == "twosided" else bsdf
    blend = {"type": "blendbsdf", "weight": {"type": "mesh_attribute", "name": CAVITY_ATTRIBUTE},
             "bsdf_0": black, "bsdf_1": inner}
    return {"type": "twosided", "material": blend}


def _rgb(value) -> dict:
    return {"type": "rgb", "value": [float(c) for c in tuple(value)[:3]]}


_CHANNELS = {"r": 0, "g": 1, "b": 2, "a": 3}


def _read_channel(path: str, output: str, tex: UsdShade.Shader, time: Usd.TimeCode,
                  threshold: float):
    """One channel of a texture as a one-channel mi.Bitmap, raw (opacity is not colour);
    the alpha of an image without one is 1, as UsdUVTexture says."""
    import mitsuba as mi

    read = _read_pixels(path)
    if read is None:
        return None
    pixels = np.asarray(read[1], dtype=np.float32)
    if pixels.ndim == 2:
        pixels = pixels[:, :, None]
    channel = _CHANNELS.get(output, 3)
    if channel >= pixels.shape[2]:
        plane = np.ones(pixels.shape[:2], np.float32) if channel == 3 else pixels[:, :, 0]
    else:
        plane = pixels[:, :, channel]
    scale, bias = _value(tex, "scale", time), _value(tex, "bias", time)
    if scale is not None:
        plane = plane * float(tuple(scale)[channel])
    if bias is not None:
        plane = plane + float(tuple(bias)[channel])
    plane = np.clip(plane, 0.0, 1.0)
    if threshold > 0:
        plane = (plane >= threshold).astype(np.float32)
    return mi.Bitmap(np.ascontiguousarray(plane[:, :, None], dtype=np.float32))


def _cached_linear(path: str, space: str, tex: UsdShade.Shader, time: Usd.TimeCode):
    """:func:`_read_linear` through the render buffer cache (render/buffer_cache.py): the
    decode to linear floats is done once per file, colour space, scale and bias."""
    import mitsuba as mi

    from . import buffer_cache

    scale, bias = _value(tex, "scale", time), _value(tex, "bias", time)
    key = buffer_cache.texture_key(path, space, None if scale is None else tuple(scale),
                                   None if bias is None else tuple(bias))
    stored = buffer_cache.load(key)
    if stored is not None and "pixels" in stored:
        return mi.Bitmap(stored["pixels"])
    pixels = _read_linear(path, space, tex, time)
    if pixels is None:
        return None
    buffer_cache.store(key, {"pixels": pixels})
    return mi.Bitmap(pixels)


def _read_pixels(path: str):
    """A texture file's ImageBuf and its float pixels, or None if it cannot be read (a FIFO
    or device is not opened: it would block the reader)."""
    import OpenImageIO as oiio

    from diviseme.input_files import special_kind

    if special_kind(path) is not None:
        return None
    buf = oiio.ImageBuf(path)
    if buf.has_error or buf.spec().nchannels == 0:
        return None
    pixels = buf.get_pixels(oiio.FLOAT)
    if pixels is None or buf.has_error:
        return None
    return buf, pixels


def _read_linear(path: str, space: str, tex: UsdShade.Shader, time: Usd.TimeCode):
    """A texture as linear float pixels (H, W, 3) (sRGB decoded by OCIO), or None if
    unreadable."""
    import OpenImageIO as oiio

    read = _read_pixels(path)
    if read is None:
        return None
    buf, pixels = read
    is_8bit = buf.spec().format == oiio.UINT8
    if space == "sRGB" or (space == "auto" and is_8bit):
        floats = oiio.ImageBuf(oiio.ImageSpec(buf.spec().width, buf.spec().height,
                                              buf.spec().nchannels, oiio.FLOAT))
        floats.set_pixels(oiio.ROI(), np.ascontiguousarray(pixels, np.float32))
        converted = oiio.ImageBufAlgo.colorconvert(floats, colour.resolve(colour.SRGB, "sRGB"),
                                                   colour.resolve(colour.LINEAR, "scene_linear"))
        if not converted.has_error:
            pixels = converted.get_pixels(oiio.FLOAT)
    pixels = np.asarray(pixels, dtype=np.float32)
    if pixels.ndim == 2:
        pixels = pixels[:, :, None]
    if pixels.shape[2] == 1:
        pixels = np.repeat(pixels, 3, axis=2)
    pixels = pixels[:, :, :3]
    scale = _value(tex, "scale", time)
    bias = _value(tex, "bias", time)
    if scale is not None:
        pixels = pixels * np.array(tuple(scale)[:3], dtype=np.float32)
    if bias is not None:
        pixels = pixels + np.array(tuple(bias)[:3], dtype=np.float32)
    return np.ascontiguousarray(pixels, dtype=np.float32)
