"""Denoising of rendered frames: Intel Open Image Denoise on the CPU, OptiX on CUDA variants."""

from __future__ import annotations

import contextlib

import numpy as np

from diviseme.errors import RenderError

INSTALL_HINT = ("the denoiser needs Intel Open Image Denoise's Python binding, a dependency "
                "of diviseme that is missing or broken here: pip install pyoidn; "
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


class OidnDenoiser:
    """OIDN's ``RT`` filter, HDR, with albedo and normal guides, on the CPU device.

    OIDN takes linear HDR colour (non-negative), albedo in [0, 1] and normals in [-1, 1] in
    any consistent space; the renderer's are world space (its ``sh_normal`` AOV). The guides
    are averaged over the pixel's samples like the beauty, so at few samples they carry
    noise of their own. With ``prefilter`` (the default) each guide is first denoised by an
    ``RT`` filter of its own and the beauty then filtered with ``cleanAux``: OIDN's
    documented way to the best picture from noisy guides, which lets a preset take fewer
    samples. Without it OIDN filters the guides inside the one pass (``cleanAux`` off).

    The filters and their images are made once per frame size and reused, so a sequence
    commits them once.
    """

    def __init__(self, quality: str = "high", prefilter: bool = True,
                 guide_quality: str | None = None, clean_aux: bool | None = None):
        self.quality = quality
        self.prefilter = prefilter
        self.guide_quality = guide_quality or quality
        self.clean_aux = prefilter if clean_aux is None else clean_aux
        self._shape: tuple[int, int] | None = None
        self._device = None
        self._filters: list = []
        self._images: dict[str, np.ndarray] = {}

    @classmethod
    def configured(cls, quality: str | None = None) -> OidnDenoiser:
        """The denoiser render/quality.json's ``denoiser`` entry describes, at ``quality``
        when given (a preset's own)."""
        from .quality import denoiser_settings

        settings = denoiser_settings()
        guides = settings["guides"]
        return cls(quality or settings["quality"], prefilter=guides == "prefiltered",
                   clean_aux=guides != "noisy")

    @property
    def name(self) -> str:
        guides = ("prefiltered guides" if self.prefilter else
                  "guides taken as clean" if self.clean_aux else "guides filtered with the beauty")
        return (f"Open Image Denoise {oidn_version()} (CPU, RT filter, {self.quality} quality, "
                f"{guides})")

    def _filter(self, inputs: dict[str, str], output: str, clean_aux: bool, quality: str):
        import pyoidn

        flt = pyoidn.Filter(self._device, pyoidn.OIDN_FILTER_TYPE_RT)
        for slot, name in inputs.items():
            flt.set_image(slot, self._images[name], pyoidn.OIDN_FORMAT_FLOAT3)
        flt.set_image(pyoidn.OIDN_IMAGE_OUTPUT, self._images[output], pyoidn.OIDN_FORMAT_FLOAT3)
        if pyoidn.OIDN_IMAGE_COLOR in inputs:
            flt.set_bool("hdr", True)
            flt.set_bool("cleanAux", clean_aux)
        flt.set_quality(getattr(pyoidn, f"OIDN_QUALITY_{quality.upper()}"))
        flt.commit()
        self._check("setting up the filter")
        return flt

    def _check(self, doing: str) -> None:
        error = self._device.get_error()
        if error:
            raise RenderError(f"Open Image Denoise failed {doing}: {error}")

    def _setup(self, shape: tuple[int, int]) -> None:
        import pyoidn

        self.close()
        self._device = pyoidn.Device(pyoidn.OIDN_DEVICE_TYPE_CPU)
        self._device.commit()
        self._check("starting")
        h, w = shape
        names = ("color", "albedo", "normal", "output", "albedo_out", "normal_out")
        self._images = {n: np.zeros((h, w, 3), np.float32) for n in names}
        c, a, n = pyoidn.OIDN_IMAGE_COLOR, pyoidn.OIDN_IMAGE_ALBEDO, pyoidn.OIDN_IMAGE_NORMAL
        if self.prefilter:
            g = self.guide_quality
            self._filters = [self._filter({a: "albedo"}, "albedo_out", False, g),
                             self._filter({n: "normal"}, "normal_out", False, g),
                             self._filter({c: "color", a: "albedo_out", n: "normal_out"},
                                          "output", True, self.quality)]
        else:
            self._filters = [self._filter({c: "color", a: "albedo", n: "normal"}, "output",
                                          self.clean_aux, self.quality)]
        self._shape = shape

    def close(self) -> None:
        for flt in self._filters:
            flt.release()
        if self._device is not None:
            self._device.release()
        self._filters, self._device, self._shape = [], None, None

    def __del__(self):
        with contextlib.suppress(Exception):
            self.close()

    def __call__(self, rgb: np.ndarray, albedo: np.ndarray, normal: np.ndarray) -> np.ndarray:
        shape = tuple(np.shape(rgb)[:2])
        try:
            if shape != self._shape:
                self._setup(shape)
            images = self._images
            images["color"][...] = _clean(rgb, 0.0, np.finfo(np.float32).max)
            images["albedo"][...] = _clean(albedo, 0.0, 1.0)
            images["normal"][...] = _clean(normal, -1.0, 1.0)
            for flt in self._filters:
                flt.execute()
            self._check("filtering the frame")
        except (RuntimeError, ValueError, TypeError, OSError) as exc:
            self.close()
            raise RenderError(f"Open Image Denoise failed: {exc}") from None
        return images["output"].copy()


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


def for_render(variant: str, width: int, height: int, sensor=None, quality: str | None = None):
    """The denoiser for frames of this variant: OptiX on CUDA, else OIDN (checked present)
    at ``quality`` (None: render/quality.json's denoiser entry)."""
    if variant.startswith("cuda"):
        to_sensor = sensor.world_transform().inverse() if sensor is not None else None
        return OptixDenoiser(width, height, to_sensor)
    check_available(variant)
    return OidnDenoiser.configured(quality)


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
