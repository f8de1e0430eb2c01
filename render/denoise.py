"""Denoising of rendered frames: Intel Open Image Denoise on the CPU, OptiX on CUDA variants."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from diviseme.errors import RenderError

INSTALL_HINT = ("the denoiser needs Intel Open Image Denoise's Python binding: "
                "pip install pyoidn (or pip install 'diviseme[denoise]'); "
                "or render without it: --no-denoise")


def oidn_version() -> str | None:
    """The Open Image Denoise library version, or None when the binding is not installed."""
    try:
        import pyoidn
    except (ImportError, OSError):
        return None
    return str(getattr(pyoidn.version, "oidn_version", "") or "2")


def check_available(variant: str) -> None:
    """Raise the one-line RenderError saying how to get the denoiser when it is missing.

    CUDA variants use Mitsuba's own OptiX denoiser, which ships with Mitsuba.
    """
    if variant.startswith("cuda"):
        return
    if oidn_version() is None:
        raise RenderError(INSTALL_HINT)


def _clean(image: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """Finite values in [lo, hi] as contiguous float32 (OIDN's inputs must be in range)."""
    out = np.nan_to_num(np.asarray(image, dtype=np.float32), nan=0.0, posinf=hi, neginf=lo)
    return np.ascontiguousarray(np.clip(out, lo, hi))


@dataclass
class OidnDenoiser:
    """OIDN's ``RT`` filter, HDR, with albedo and normal guides, on the CPU device.

    OIDN takes linear HDR colour (non-negative), albedo in [0, 1] and normals in [-1, 1] in
    any consistent space; the renderer's are world space (its ``sh_normal`` AOV). The guides
    are averaged over the pixel's samples like the beauty, so OIDN prefilters them
    (``cleanAux`` off).
    """

    quality: str = "high"

    @property
    def name(self) -> str:
        return f"Open Image Denoise {oidn_version()} (CPU, RT filter, {self.quality} quality)"

    def __call__(self, rgb: np.ndarray, albedo: np.ndarray, normal: np.ndarray) -> np.ndarray:
        import pyoidn

        colour = _clean(rgb, 0.0, np.finfo(np.float32).max)
        try:
            return pyoidn.denoise(colour, _clean(albedo, 0.0, 1.0), _clean(normal, -1.0, 1.0),
                                  hdr=True, clean_aux=False, quality=self.quality)
        except (RuntimeError, ValueError, TypeError) as exc:
            raise RenderError(f"Open Image Denoise failed: {exc}") from None


class OptixDenoiser:
    """Mitsuba's wrapper of the OptiX AI denoiser, for the CUDA variants.

    OptiX wants normals in the camera's space; ``to_sensor`` turns the world-space AOV.
    """

    name = "OptiX AI denoiser (CUDA)"

    def __init__(self, width: int, height: int, to_sensor):
        import mitsuba as mi

        self._mi = mi
        self._to_sensor = to_sensor
        self._denoiser = mi.OptixDenoiser([width, height], albedo=True, normals=True,
                                          temporal=False)

    def __call__(self, rgb: np.ndarray, albedo: np.ndarray, normal: np.ndarray) -> np.ndarray:
        mi = self._mi
        tensor = lambda a: mi.TensorXf(np.ascontiguousarray(a, dtype=np.float32))  # noqa: E731
        out = self._denoiser(tensor(rgb), albedo=tensor(albedo), normals=tensor(normal),
                             to_sensor=self._to_sensor)
        return np.array(out, dtype=np.float32)[..., :3]


def for_render(variant: str, width: int, height: int, sensor=None):
    """The denoiser for frames of this variant: OptiX on CUDA, else OIDN (checked present)."""
    if variant.startswith("cuda"):
        to_sensor = sensor.world_transform().inverse() if sensor is not None else None
        return OptixDenoiser(width, height, to_sensor)
    check_available(variant)
    return OidnDenoiser()


def denoise_layers(layers: dict, denoiser, keep_raw: bool = True) -> dict:
    """The frame's layers with a denoised beauty; the raw one under ``raw`` when kept.

    Only colour is denoised: alpha (coverage) keeps the render's own value, so the picture
    composites over a plate exactly as the undenoised one would.
    """
    rgba = layers["RGBA"]
    clean = np.empty_like(rgba)
    clean[..., :3] = denoiser(rgba[..., :3], layers["albedo"], layers["normal"])
    clean[..., 3] = rgba[..., 3]
    out = dict(layers, RGBA=clean)
    if keep_raw:
        out["raw"] = rgba
    return out
