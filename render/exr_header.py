"""OpenEXR's standard header attributes for a rendered frame: colour space, camera matrices,
software and capture date (``ImfStandardAttributes.h``)."""

from __future__ import annotations

import math
import os
import time

import numpy as np

from diviseme.errors import InputError

from .camera import View
from .colorspace import ColorSpace


def cap_date(now: float | None = None) -> tuple[str, float]:
    """``capDate`` ("YYYY:MM:DD HH:MM:SS", OpenEXR's form) and ``utcOffset`` for a render
    started now, in UTC; SOURCE_DATE_EPOCH, when set, stands for now, so a render can be
    repeated to the same bytes (https://reproducible-builds.org/specs/source-date-epoch/)."""
    if now is None:
        epoch = os.environ.get("SOURCE_DATE_EPOCH")
        if epoch is not None:
            try:
                now = int(epoch.strip())
            except ValueError:
                raise InputError(f"SOURCE_DATE_EPOCH={epoch!r} is not a whole number of "
                                 "seconds since 1970-01-01 UTC") from None
        else:
            now = time.time()
    return time.strftime("%Y:%m:%d %H:%M:%S", time.gmtime(now)), 0.0


def world_to_camera(view: View, to_render: np.ndarray) -> np.ndarray:
    """Stage world space to OpenEXR's camera space (RenderMan's: left-handed, x right, y up,
    +z the viewing direction), in stage units; a row-vector matrix as Imath multiplies."""
    right, up, forward = view.basis()
    scale = float(np.linalg.norm(to_render[0, :3]))  # stage units -> metres
    move = np.eye(4)
    move[3, :3] = -view.origin
    axes = np.eye(4)
    axes[:3, :3] = np.stack([right, up, forward], axis=1)
    back = np.diag([1 / scale, 1 / scale, 1 / scale, 1.0])  # metres -> stage units
    return to_render @ move @ axes @ back


def camera_to_ndc(view: View, width: int, height: int) -> np.ndarray:
    """Camera space to OpenEXR's NDC: (0, 0) the display window's top left, (1, 1) its
    bottom right, after the divide by w; z maps near..far to 0..1."""
    tx = math.tan(math.radians(view.fov_x_deg) / 2)
    ty = tx * height / width
    near, far = view.near, view.far
    m = np.zeros((4, 4))
    m[0, 0] = 1 / (2 * tx)
    m[1, 1] = -1 / (2 * ty)
    m[2, 0] = m[2, 1] = 0.5
    m[2, 2] = far / (far - near)
    m[2, 3] = 1.0
    m[3, 2] = -far * near / (far - near)
    return m


def to_ndc(matrix: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Points (N, 3) through a row-vector world-to-NDC matrix, divided by w: (N, 2)."""
    h = np.c_[np.atleast_2d(points), np.ones(len(np.atleast_2d(points)))] @ matrix
    return h[:, :2] / h[:, 3:4]


def standard_attributes(view: View, to_render: np.ndarray, width: int, height: int,
                        space: ColorSpace, software: str, date: tuple[str, float]) -> dict:
    """The header attributes every frame of a render carries, by OpenEXR's names."""
    w2c = world_to_camera(view, to_render)
    scale = float(np.linalg.norm(to_render[0, :3]))
    # NDC's projection works on metres (the view's clipping is in metres); undo the units back
    metres = np.diag([scale, scale, scale, 1.0])
    return {
        "chromaticities": space.chromaticities,
        "colorInteropID": space.interop_id,
        "worldToCamera": w2c.astype(np.float32),
        "worldToNDC": (w2c @ metres @ camera_to_ndc(view, width, height)).astype(np.float32),
        "software": software,
        "capDate": date[0],
        "utcOffset": date[1],
    }
