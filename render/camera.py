"""The shot's UsdGeom.Camera, or a framing camera on the subject, as a Mitsuba sensor."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pxr import Usd, UsdGeom

from diviseme.errors import StageError

from .lights import default_rig, orbit


@dataclass
class View:
    """Where the camera is, in render space (metres, Y up)."""

    origin: np.ndarray
    target: np.ndarray
    up: np.ndarray
    fov_x_deg: float
    near: float
    far: float
    source: str  # the camera prim path, or "framing camera"

    def basis(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Unit right, up and forward (viewing) directions in render space."""
        forward = self.target - self.origin
        forward = forward / np.linalg.norm(forward)
        right = np.cross(forward, self.up)
        right = right / np.linalg.norm(right)
        return right, np.cross(right, forward), forward


def find_camera(stage: Usd.Stage, path: str | None) -> UsdGeom.Camera | None:
    if path:
        prim = stage.GetPrimAtPath(path)
        if not prim or not prim.IsA(UsdGeom.Camera):
            raise StageError("no UsdGeom.Camera here; pass --camera with a camera's prim path",
                             path)
        return UsdGeom.Camera(prim)
    for prim in stage.Traverse():
        if prim.IsA(UsdGeom.Camera):
            return UsdGeom.Camera(prim)
    return None


#: UsdRenderSettings' aspectRatioConformPolicy values this renderer follows
CONFORM_POLICIES = ("expandAperture", "cropAperture", "adjustApertureWidth",
                    "adjustApertureHeight")


def conformed_width(h_aperture: float, v_aperture: float, aspect: float,
                    policy: str = "expandAperture") -> float:
    """The horizontal aperture that gives an image of ``aspect`` (width / height), as
    UsdRenderSettings' aspectRatioConformPolicy says: expandAperture (USD's default) widens
    or heightens the gate so all of it stays in the picture, cropAperture cuts it, the
    adjust policies keep one side and follow the image with the other."""
    gate = h_aperture / v_aperture
    if policy == "adjustApertureWidth":
        return v_aperture * aspect
    if policy == "adjustApertureHeight":
        return h_aperture
    wider = aspect > gate
    if policy == "cropAperture":
        return h_aperture if wider else v_aperture * aspect
    return v_aperture * aspect if wider else h_aperture


def usd_view(camera: UsdGeom.Camera, time: Usd.TimeCode, to_render: np.ndarray,
             aspect: float | None = None, conform: str = "expandAperture") -> View:
    """The camera's pose, horizontal field of view (its gate conformed to the image's
    ``aspect``) and clipping in render space."""
    world = np.array(camera.ComputeLocalToWorldTransform(time)).reshape(4, 4) @ to_render
    origin = world[3, :3]
    forward = -world[2, :3] / np.linalg.norm(world[2, :3])
    up = world[1, :3] / np.linalg.norm(world[1, :3])
    focal = float(camera.GetFocalLengthAttr().Get(time))
    aperture = float(camera.GetHorizontalApertureAttr().Get(time))
    vertical = float(camera.GetVerticalApertureAttr().Get(time))
    if focal <= 0 or aperture <= 0 or vertical <= 0:
        raise StageError(f"focal length {focal} and apertures {aperture} x {vertical} must be "
                         "positive", str(camera.GetPath()))
    if aspect is not None:
        aperture = conformed_width(aperture, vertical, aspect, conform)
    near, far = camera.GetClippingRangeAttr().Get(time)
    scale = float(np.linalg.norm(to_render[0, :3]))  # stage units -> metres
    return View(origin, origin + forward, up, math.degrees(2 * math.atan(aperture / (2 * focal))),
                float(near) * scale, float(far) * scale, str(camera.GetPath()))


def framing_view(lo: np.ndarray, hi: np.ndarray, aspect: float) -> View:
    """Three-quarter view that fits the subject's bounds (render space, +Z its front)."""
    framing = default_rig()["framing"]
    target = 0.5 * (lo + hi)
    radius = 0.5 * float(np.linalg.norm(hi - lo))
    fov_x = float(framing["fov_deg"])
    fov_y = 2 * math.degrees(math.atan(math.tan(math.radians(fov_x) / 2) / aspect))
    half = math.radians(min(fov_x, fov_y)) / 2
    distance = radius / math.sin(half) * float(framing["fill"])
    up = np.array([0.0, 1.0, 0.0])
    origin = orbit(target, np.array([0.0, 0.0, 1.0]), up, framing["azimuth_deg"],
                   framing["elevation_deg"], distance)
    return View(origin, target, up, fov_x, distance * 0.01, distance * 10, "framing camera")


def sensor_dict(view: View, width: int, height: int, spp: int) -> dict:
    import mitsuba as mi

    to_world = mi.ScalarTransform4f().look_at(origin=view.origin.tolist(),
                                              target=view.target.tolist(), up=view.up.tolist())
    return {
        "type": "perspective", "fov_axis": "x", "fov": view.fov_x_deg,
        "near_clip": view.near, "far_clip": view.far, "to_world": to_world,
        # A box filter: each sample lands in its own pixel only, so no pixel sums samples
        # from other threads in a racing order (renders repeat bit for bit) and the noise
        # stays per pixel, uncorrelated, which is what the denoiser was trained on.
        "film": {"type": "hdrfilm", "width": width, "height": height, "pixel_format": "rgba",
                 "rfilter": {"type": "box"}},
        "sampler": sampler_dict(spp),
    }


def sampler_dict(spp: int) -> dict:
    """A jittered grid where ``spp`` is a square (16, 64, 256: half the grain of independent
    samples at the same count), else independent samples; never a changed sample count."""
    root = int(round(spp ** 0.5))
    kind = "stratified" if root * root == spp and spp > 1 else "independent"
    return {"type": kind, "sample_count": spp}


def project(view: View, points: np.ndarray, width: int, height: int) -> np.ndarray:
    """Pixel (column, row) of render-space points seen by ``view``; rows grow downwards."""
    right, up, forward = view.basis()
    rel = np.atleast_2d(points) - view.origin
    z = rel @ forward
    tx = math.tan(math.radians(view.fov_x_deg) / 2)
    ty = tx * height / width
    x = (rel @ right) / (z * tx)
    y = (rel @ up) / (z * ty)
    return np.stack([(x + 1) / 2 * width, (1 - y) / 2 * height], axis=1)
