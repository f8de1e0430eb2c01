"""Rasterises a mesh's face-varying UVs: per-point values interpolated into texture space.

Every texel centre inside a triangle of the UV layout gets the barycentric mix of the
values at that triangle's points (positions, region weights, anything per point); texels
outside every triangle take their nearest covered neighbour's value, so bilinear lookups
at the edge of a UV island never pull in the background.
"""

from __future__ import annotations

import numpy as np

from .geometry import MeshData

__all__ = ["bake_attributes"]

#: Triangles rasterised at once (bounds the candidate texels held in memory).
CHUNK = 4096
#: Barycentric slack, so texels on a shared edge are never missed by both triangles.
EDGE = 1e-4


def _corner_triangles(counts: np.ndarray) -> np.ndarray:
    """(T, 3) corner indices of the fan triangulation of every face."""
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    n_tri = np.maximum(counts - 2, 0)
    face = np.repeat(np.arange(len(counts)), n_tri)
    local = np.arange(n_tri.sum()) - np.repeat(np.cumsum(n_tri) - n_tri, n_tri)
    first = starts[face]
    return np.stack([first, first + local + 1, first + local + 2], axis=1)


def bake_attributes(part: MeshData, values: np.ndarray, width: int, height: int) -> np.ndarray:
    """(height, width, k) image of the per-point ``values`` (N, k); row 0 is the top (v = 1)."""
    from scipy import ndimage

    values = np.asarray(values, dtype=np.float64).reshape(len(part.points), -1)
    corners = _corner_triangles(part.counts)
    st = part.st if part.st_face_varying else part.st[part.indices]
    pix = np.stack([st[:, 0] * width - 0.5, (1.0 - st[:, 1]) * height - 0.5], axis=1)
    out = np.zeros((height, width, values.shape[1]))
    filled = np.zeros((height, width), dtype=bool)
    for begin in range(0, len(corners), CHUNK):
        tri = corners[begin:begin + CHUNK]
        uv = pix[tri]  # (T, 3, 2)
        lo = np.clip(np.floor(uv.min(1)).astype(np.int64), 0, [width - 1, height - 1])
        hi = np.clip(np.ceil(uv.max(1)).astype(np.int64), 0, [width - 1, height - 1])
        size = hi - lo + 1
        n = size[:, 0] * size[:, 1]
        which = np.repeat(np.arange(len(tri)), n)
        local = np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)
        px = lo[which, 0] + local % size[which, 0]
        py = lo[which, 1] + local // size[which, 0]
        a, b, c = uv[which, 0], uv[which, 1], uv[which, 2]
        e0, e1 = b - a, c - a
        e2 = np.stack([px, py], 1) - a
        denom = e0[:, 0] * e1[:, 1] - e1[:, 0] * e0[:, 1]
        ok = np.abs(denom) > 1e-12
        safe = np.where(ok, denom, 1.0)
        l1 = (e2[:, 0] * e1[:, 1] - e1[:, 0] * e2[:, 1]) / safe
        l2 = (e0[:, 0] * e2[:, 1] - e2[:, 0] * e0[:, 1]) / safe
        l0 = 1.0 - l1 - l2
        keep = ok & (l0 >= -EDGE) & (l1 >= -EDGE) & (l2 >= -EDGE)
        pts = part.indices[tri[which[keep]]]  # (K, 3) point indices
        mix = (l0[keep, None] * values[pts[:, 0]] + l1[keep, None] * values[pts[:, 1]]
               + l2[keep, None] * values[pts[:, 2]])
        out[py[keep], px[keep]] = mix
        filled[py[keep], px[keep]] = True
    if filled.any() and not filled.all():
        _, (iy, ix) = ndimage.distance_transform_edt(~filled, return_indices=True)
        out = out[iy, ix]
    return out
