"""Quality presets (draft, review, final) from ``quality.json``, and the image measure behind them.

A preset is a sample count and whether to denoise, chosen by ``benchmarks/bench_quality.py``
as the cheapest setting whose frames reach the preset's SSIM against a high-sample reference
of the sample head. The measure is SSIM (Wang et al. 2004: 11x11 Gaussian window, sigma 1.5,
K1 0.01, K2 0.03) of the display picture's luma, averaged over the pixels the head covers.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from pathlib import Path

import numpy as np

from diviseme.datafiles import load_json
from diviseme.errors import DatabaseError, InputError

from .review import BACKDROP as REVIEW_BACKDROP

PRESETS_PATH = Path(__file__).resolve().parent / "quality.json"
SCHEMA = "diviseme.RenderQuality"


@dataclass(frozen=True)
class Preset:
    name: str
    spp: int
    denoise: bool
    min_ssim: float | None  # what the preset is held to; None: no promise (draft)
    purpose: str
    aov_spp: int | None = None  # the depth, normal and albedo layers' samples; None: spp
    denoiser_quality: str | None = None  # OIDN's quality for this preset; None: denoiser's


@cache
def presets(path: str | Path = PRESETS_PATH) -> dict[str, Preset]:
    """Every preset of the data file, by name, checked."""
    data = load_json(path, SCHEMA)
    table = data.get("presets")
    if not isinstance(table, dict) or not table:
        raise DatabaseError("'presets' must be an object of named presets", str(path))
    out = {}
    for name, entry in table.items():
        where = f"{path}: presets.{name}"
        spp, denoise = entry.get("spp"), entry.get("denoise")
        if not isinstance(spp, int) or isinstance(spp, bool) or not 1 <= spp <= 65536:
            raise DatabaseError(f"spp must be an integer in 1..65536, not {spp!r}", where)
        if not isinstance(denoise, bool):
            raise DatabaseError(f"denoise must be true or false, not {denoise!r}", where)
        target = entry.get("min_ssim")
        if target is not None and not (isinstance(target, float) and 0.0 < target <= 1.0):
            raise DatabaseError(f"min_ssim must be a number in (0, 1] or null, not {target!r}",
                                where)
        aov_spp = entry.get("aov_spp")
        if aov_spp is not None and (not isinstance(aov_spp, int) or isinstance(aov_spp, bool)
                                    or not 1 <= aov_spp <= spp):
            raise DatabaseError(f"aov_spp must be null or an integer in 1..spp ({spp}), not "
                                f"{aov_spp!r}", where)
        oidn = entry.get("denoiser_quality")
        if oidn is not None and oidn not in OIDN_QUALITIES:
            raise DatabaseError(f"denoiser_quality must be null or one of "
                                f"{', '.join(OIDN_QUALITIES)}, not {oidn!r}", where)
        out[name] = Preset(name, spp, denoise, target, str(entry.get("purpose", "")), aov_spp,
                           oidn)
    return out


def resolve(name: str) -> Preset:
    """The preset called ``name``, or an InputError listing the valid ones."""
    known = presets()
    if name not in known:
        raise InputError(f"unknown quality {name!r}; choose one of {', '.join(known)}")
    return known[name]


DEFAULT = "review"  # the preset a render takes when neither a preset nor samples are asked for


def sample_settings(quality: str | None, spp: int | None,
                    denoise: bool | None) -> tuple[int, bool]:
    """Samples per pixel and denoising: the preset's, each overridden when given.

    With nothing asked for (no preset, no spp, no denoise) a render takes the ``review``
    preset, so the first frame an artist sees is already a denoised review frame. ``none``
    (or spp or denoise given without a preset) is no preset: 64 spp, undenoised unless
    asked.
    """
    if quality is None and spp is None and denoise is None:
        quality = DEFAULT
    if quality is None or quality == "none":
        return (64 if spp is None else spp), bool(denoise)
    preset = resolve(quality)
    return (preset.spp if spp is None else spp), (preset.denoise if denoise is None else denoise)


def render_settings(quality: str | None, spp: int | None, denoise: bool | None) -> dict:
    """:func:`sample_settings` as the render settings' ``spp``, ``denoise``, ``aov_spp``
    (the preset's samples for the depth, normal and albedo layers, which a denoised frame
    uses as the denoiser's guides; None: as many as the beauty's) and ``denoiser_quality``
    (the preset's OIDN quality; None: render/quality.json's denoiser entry)."""
    spp_, denoise_ = sample_settings(quality, spp, denoise)
    if quality is None and spp is None and denoise is None:
        quality = DEFAULT
    preset = presets().get(quality) if quality not in (None, "none") else None
    own = preset is not None and denoise_
    return {"spp": spp_, "denoise": denoise_, "aov_spp": preset.aov_spp if own else None,
            "denoiser_quality": preset.denoiser_quality if own else None}


GUIDES = ("noisy", "clean", "prefiltered")
OIDN_QUALITIES = ("high", "balanced", "fast")


@cache
def denoiser_settings(path: str | Path = PRESETS_PATH) -> dict:
    """How Open Image Denoise filters every denoised frame: its quality and how the albedo
    and normal guides are treated (``noisy``: filtered inside the beauty's pass; ``clean``:
    taken as noise-free, ``cleanAux``; ``prefiltered``: denoised first, then ``cleanAux``)."""
    data = load_json(path, SCHEMA)
    entry = data.get("denoiser", {"quality": "high", "guides": "noisy"})
    where = f"{path}: denoiser"
    if not isinstance(entry, dict):
        raise DatabaseError("'denoiser' must be an object with quality and guides", where)
    quality, guides = entry.get("quality", "high"), entry.get("guides", "noisy")
    if quality not in OIDN_QUALITIES:
        raise DatabaseError(f"quality must be one of {', '.join(OIDN_QUALITIES)}, not "
                            f"{quality!r}", where)
    if guides not in GUIDES:
        raise DatabaseError(f"guides must be one of {', '.join(GUIDES)}, not {guides!r}", where)
    return {"quality": quality, "guides": guides}


# -- the measure -----------------------------------------------------------------------------

BACKDROP = np.array(REVIEW_BACKDROP, dtype=np.float64)  # what the proxies put behind alpha
_REC709_LUMA = np.array([0.2126, 0.7152, 0.0722])


def display_rgb(rgba: np.ndarray) -> np.ndarray:
    """The picture a viewer sees: premultiplied linear Rec.709 over the review backdrop,
    clipped to the display and sRGB-encoded (as the proxies are)."""
    rgba = np.asarray(rgba, dtype=np.float64)
    linear = rgba[..., :3] + (1.0 - rgba[..., 3:4]) * BACKDROP
    linear = np.clip(linear, 0.0, 1.0)
    return np.where(linear <= 0.0031308, 12.92 * linear,
                    1.055 * np.power(linear, 1 / 2.4) - 0.055)


def display_luma(rgba: np.ndarray) -> np.ndarray:
    """Rec.709 luma of :func:`display_rgb`."""
    return display_rgb(rgba) @ _REC709_LUMA


def face_region(reference_rgba: np.ndarray) -> np.ndarray:
    """Pixels the head covers in the reference (alpha above 0.99)."""
    return np.asarray(reference_rgba)[..., 3] > 0.99


def ssim_map(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Per-pixel SSIM of two images in [0, 1] (Wang et al.: Gaussian sigma 1.5, 11x11)."""
    from scipy.ndimage import gaussian_filter

    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    blur = lambda x: gaussian_filter(x, 1.5, truncate=3.5, mode="reflect")  # noqa: E731
    c1, c2 = 0.01 ** 2, 0.03 ** 2
    mu_a, mu_b = blur(a), blur(b)
    var_a = blur(a * a) - mu_a ** 2
    var_b = blur(b * b) - mu_b ** 2
    cov = blur(a * b) - mu_a * mu_b
    return ((2 * mu_a * mu_b + c1) * (2 * cov + c2)) / \
        ((mu_a ** 2 + mu_b ** 2 + c1) * (var_a + var_b + c2))


def region_ssim(rgba: np.ndarray, reference_rgba: np.ndarray, mask: np.ndarray) -> float:
    """Mean SSIM of the display luma over the pixels of ``mask`` (the mouth's box, say)."""
    mask = np.asarray(mask, dtype=bool)
    if not mask.any():
        raise InputError("the region to compare is empty")
    return float(ssim_map(display_luma(rgba), display_luma(reference_rgba))[mask].mean())


def face_ssim(rgba: np.ndarray, reference_rgba: np.ndarray) -> float:
    """Mean SSIM of the display luma over the head's pixels in the reference."""
    mask = face_region(reference_rgba)
    if not mask.any():
        raise InputError("the reference frame shows no head: nothing to compare")
    return float(ssim_map(display_luma(rgba), display_luma(reference_rgba))[mask].mean())
