"""Poses the sample head from basic controls; each blendshape is a pose minus the rest."""

from __future__ import annotations

import numpy as np

from ..errors import DatabaseError
from .geometry import MeshData

__all__ = ["CONTROLS", "jaw_weights", "pose", "shape_offsets"]

CONTROLS = (
    "jawDeg",
    "close",
    "part",
    "round",
    "protrude",
    "spread",
    "upperRaise",
    "tuck",
    "tongueOut",
    "tongueUp",
    "cornerUp",
    "cheekRaise",
    "blinkLeft",
    "blinkRight",
    "brow",
)


def _smooth(e0: float, e1: float, x: np.ndarray) -> np.ndarray:
    t = np.clip((x - e0) / (e1 - e0), 0.0, 1.0)
    return t * t * (3 - 2 * t)


def _bell(x: np.ndarray) -> np.ndarray:
    return np.where(np.abs(x) < 1.0, np.cos(0.5 * np.pi * np.clip(x, -1, 1)) ** 2, 0.0)


def jaw_weights(face: MeshData, params: dict) -> np.ndarray:
    """0..1 per face vertex: how much of the jaw's rotation it follows."""
    p = face.points
    side, s = face.tags["side"], face.tags["s"]
    hinge = np.asarray(params["skeleton"]["jaw"], float)
    mouth = params["mouth"]
    yc, zc = mouth["slit_height"], 9.0
    z, y = p[:, 2], p[:, 1]
    # above this line the skull holds; it runs from the mouth corner back to the hinge
    y_up = np.where(z > zc, yc, yc + (hinge[1] - yc) * (zc - z) / (zc - hinge[2]))
    base = _smooth(-1.4, 1.4, y_up - y)
    k = np.clip(1.0 - s**4, 0.0, 1.0) * (np.abs(face.tags["h"]) < 3.0)
    a = np.where(side < 0, base + k * (1 - base), base * (1 - k))
    # below the mandible's lower border the neck holds
    y_lo = 9.3 + (13.0 - 9.3) * (9.5 - z) / 10.5
    return a * _smooth(-1.2, 1.2, y - y_lo + 0.6) * _smooth(-1.5, 0.5, z)


def _rotate_x(p: np.ndarray, pivot: np.ndarray, deg: np.ndarray) -> np.ndarray:
    a = np.radians(deg)
    c, s = np.cos(a), np.sin(a)
    q = p - pivot
    out = q.copy()
    out[:, 1] = q[:, 1] * c - q[:, 2] * s
    out[:, 2] = q[:, 1] * s + q[:, 2] * c
    return out + pivot


def _margins(face: MeshData) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Slit columns and the vertex ids of their upper and lower margins."""
    upper, lower = face.tags["slit_upper"], face.tags["lower_copy"]
    return face.tags["col"][upper], upper, lower


def _column_move(
    face: MeshData, pts: np.ndarray, moves: np.ndarray, side: float, reach: float
) -> None:
    """Add per-slit-column displacements to one lip, fading with height away from the margin."""
    cols, _, _ = _margins(face)
    lookup = {int(c): i for i, c in enumerate(cols)}
    col = face.tags["col"]
    sel = np.flatnonzero((face.tags["side"] == side) & np.isin(col, cols))
    idx = np.array([lookup[int(c)] for c in col[sel]], dtype=np.int64)
    fall = _bell(face.tags["h"][sel] / reach)
    pts[sel] += moves[idx] * fall[:, None]


def _lip_mask(face: MeshData, width: float, reach: float) -> np.ndarray:
    return _bell(face.tags["s"] / width) * _bell(face.tags["h"] / reach)


def pose(parts: dict[str, MeshData], controls: dict, params: dict) -> dict[str, np.ndarray]:
    """Posed points of every part for one set of control values."""
    unknown = sorted(set(controls) - set(CONTROLS))
    if unknown:
        raise DatabaseError(
            f"unknown head controls {unknown}; known: {', '.join(CONTROLS)}", "head.json"
        )
    c = {name: float(controls.get(name, 0.0)) for name in CONTROLS}
    face = parts["Face"]
    f = face.points.copy()
    tags, s, h, side = face.tags, face.tags["s"], face.tags["h"], face.tags["side"]
    x_sign = np.sign(f[:, 0])
    teeth = params["teeth"]

    # lips and cheeks in the rest frame, then the jaw carries the lower face
    if c["round"]:
        m = _lip_mask(face, 1.9, 2.4)
        f[:, 0] *= 1.0 - params["mouth"]["round_narrowing"] * c["round"] * m
    if c["spread"]:
        m = np.clip(np.abs(s), 0, 1) * _bell((np.abs(s) - 1.0) / 1.3) * _bell(h / 2.2)
        f[:, 0] += x_sign * c["spread"] * m
        f[:, 2] -= 0.35 * c["spread"] * m
    if c["protrude"]:
        f[:, 2] += c["protrude"] * _lip_mask(face, 1.7, 2.2) * np.where(side != 0, 1.0, 0.8)
    if c["cornerUp"]:
        m = _bell((np.abs(s) - 1.0) / 0.9) * _bell(h / 1.9)
        f[:, 1] += c["cornerUp"] * m
        f[:, 0] += x_sign * 0.25 * abs(c["cornerUp"]) * m
    if c["cheekRaise"]:
        for sx in (1.0, -1.0):
            d = np.linalg.norm(f - np.array([3.4 * sx, 16.3, 8.0]), axis=1)
            m = _bell(d / 2.6)
            f[:, 1] += c["cheekRaise"] * m
            f[:, 2] += 0.4 * c["cheekRaise"] * m
    if c["upperRaise"]:
        f[:, 1] += c["upperRaise"] * (side > 0) * _bell(s / 1.3) * _bell(h / 1.5)
    for eye in ("Left", "Right"):
        if c["blink" + eye]:
            f += c["blink" + eye] * tags["blink" + eye]
    if c["brow"]:
        m = _bell((f[:, 1] - 23.0) / 2.4) * _bell(f[:, 0] / 6.5) * (f[:, 2] > 4.0)
        f[:, 1] += c["brow"] * m
        if c["brow"] < 0:
            f[:, 0] -= x_sign * 0.4 * abs(c["brow"]) * m * _bell((np.abs(f[:, 0]) - 1.2) / 2.5)
            f[:, 2] += 0.2 * abs(c["brow"]) * m

    hinge = np.asarray(params["skeleton"]["jaw"], float)
    w = jaw_weights(face, params)
    f = _rotate_x(f, hinge, c["jawDeg"] * w)

    cols, up_ids, lo_ids = _margins(face)
    s_col = s[up_ids]
    inside = np.clip(1.0 - s_col**2, 0.0, 1.0)
    if c["round"]:
        # rounding seals the outer lips and leaves a small oval opening in the middle
        up, lo = f[up_ids], f[lo_ids]
        mid = 0.5 * (up + lo)
        oval = params["mouth"]["round_opening"] * np.sqrt(np.clip(1.0 - (s_col / 0.55) ** 2, 0.0, 1.0))
        half = np.zeros_like(up)
        half[:, 1] = 0.5 * oval
        _column_move(face, f, (mid + half - up) * c["round"], 1.0, 1.4)
        _column_move(face, f, (mid - half - lo) * c["round"], -1.0, 1.4)
    if c["part"]:
        opening = c["part"] * np.sqrt(inside)
        move = np.zeros((len(cols), 3))
        move[:, 1] = 0.5 * opening
        _column_move(face, f, move, 1.0, 1.3)
        _column_move(face, f, -move, -1.0, 1.3)
    if c["tuck"]:
        lower = f[lo_ids]
        z_arch = (
            teeth["arch_front_z"]
            - teeth["arch_depth"] * (lower[:, 0] / teeth["arch_half_width"]) ** 2
        )
        target = np.stack(
            [lower[:, 0], np.full(len(lower), teeth["upper_edge"] + teeth["tuck_above_edge"]),
             z_arch + teeth["tuck_in_front"]], 1
        )
        move = (target - lower) * (c["tuck"] * _bell(s_col / 1.15))[:, None]
        _column_move(face, f, move, -1.0, 1.6)
    if c["close"]:
        up, lo = f[up_ids], f[lo_ids]
        mid = 0.5 * (up + lo)
        _column_move(face, f, (mid - up) * c["close"], 1.0, 1.6)
        _column_move(face, f, (mid - lo) * c["close"], -1.0, 1.6)

    out = {"Face": f}
    tongue = parts["Tongue"].points.copy()
    tip = parts["Tongue"].tags["tip"]
    tongue[:, 2] += c["tongueOut"] * tip**2
    tongue[:, 1] += c["tongueUp"] * tip**3 + 0.15 * c["tongueOut"] * tip**2
    out["Tongue"] = _rotate_x(tongue, hinge, np.full(len(tongue), c["jawDeg"]))
    lt = parts["LowerTeeth"].points
    out["LowerTeeth"] = _rotate_x(lt, hinge, np.full(len(lt), c["jawDeg"]))
    cav = parts["MouthCavity"].points
    cy = cav[:, 1].mean()
    out["MouthCavity"] = _rotate_x(cav, hinge, c["jawDeg"] * _smooth(cy + 0.6, cy - 0.8, cav[:, 1]))
    return out


def shape_offsets(
    parts: dict[str, MeshData], controls: dict, params: dict, tolerance: float = 1e-3
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Sparse (pointIndices, offsets) per part that moves, for one shape's controls."""
    posed = pose(parts, controls, params)
    out = {}
    for name, pts in posed.items():
        delta = pts - parts[name].points
        moving = np.flatnonzero(np.abs(delta).max(axis=1) > tolerance)
        if len(moving):
            out[name] = (moving, delta[moving])
    return out
