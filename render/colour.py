"""Colour-space names for OpenColorIO: Mitsuba's rgb variants render linear Rec.709."""

from __future__ import annotations

from functools import cache

#: what Mitsuba's *_rgb variants produce and the EXR frames hold
LINEAR = "lin_rec709"
#: sRGB-encoded Rec.709, for 8-bit textures and proxies
SRGB = "srgb_tx"
#: Rec.709 encoded with the BT.1886 display's 2.4 gamma: what a movie tagged BT.709 shows
REC709_DISPLAY = "g24_rec709_tx"


@cache
def resolve(name: str, fallback: str) -> str:
    """``name`` if the active config ($OCIO or OIIO's built-in one) knows it, else fallback.

    A config's ``scene_linear`` role is often ACEScg, not Rec.709, so the explicit names
    come first and the role only where a studio config lacks them.
    """
    import OpenImageIO as oiio

    config = oiio.ColorConfig()
    known = config.resolve(name) if hasattr(config, "resolve") else name
    return name if known and known in config.getColorSpaceNames() else fallback
