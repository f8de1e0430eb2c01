"""Paints the ICT sample head's textures in its own UV layout and writes them with OpenImageIO.

Each texel is traced back through the mesh's UVs to the point of the surface it covers
(diviseme.heads.uv_raster), and painted from that point: skin tone with broad variation,
redness of cheeks, nose and ears, lips confined to the vermilion between the found
landmarks, brows, a short crop of hair, darker lid margins where ICT's lashes are dropped,
the mouth's inside; the gums and tongue told apart by their distance to the teeth; the
iris from the angle off each eye's axis. Broad changes only: at review resolutions fine
noise reads as sandpaper.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .texture import write_texture
from .uv_raster import bake_attributes

__all__ = ["write_textures"]


def _step(e0, e1, x):
    t = np.clip((x - e0) / (e1 - e0), 0.0, 1.0)
    return t * t * (3 - 2 * t)


def _mix(img, colour, amount):
    return img + (np.asarray(colour, float) - img) * np.clip(amount, 0.0, 1.0)[..., None]


def _waves(p: np.ndarray, rng, count: int, wavelength: float) -> np.ndarray:
    """Smooth 3D noise in about [-1, 1]: plane waves of one wavelength in random directions."""
    d = rng.normal(size=(count, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    phase = rng.uniform(0, 2 * np.pi, count)
    return np.cos(p @ (d.T * (2 * np.pi / wavelength)) + phase).sum(-1) / np.sqrt(count / 2)


def _lips(p, marks, spec) -> np.ndarray:
    """How much each point lies on the lips' vermilion, from the landmarks (0..1)."""
    left, right = marks["mouthCornerLeft"], marks["mouthCornerRight"]
    mid = 0.5 * (left + right)
    seam_y = 0.5 * (marks["upperLipCenter"][1] + marks["lowerLipCenter"][1])
    half = 0.5 * np.linalg.norm(left - right)
    t = np.clip(np.abs(p[..., 0] - mid[0]) / half, 0.0, 1.5)
    bell = np.sqrt(np.clip(1.0 - t * t, 0.0, 1.0))
    seam = seam_y + (mid[1] - seam_y) * np.minimum(t, 1.0) ** 2
    bow = 1.0 + spec["bow"] * (np.exp(-((t - 0.28) / 0.14) ** 2) - 0.6 * np.exp(-(t / 0.09) ** 2))
    up = seam + spec["upper_height"] * bell * bow
    down = seam - spec["lower_height"] * bell
    e = spec["edge"]
    inside = _step(up + e, up - e, p[..., 1]) * _step(down - e, down + e, p[..., 1])
    inside *= _step(1.02, 0.95, t)
    return inside * _step(mid[2] - spec["behind"], mid[2] - 0.3 * spec["behind"], p[..., 2])


def _hair(p, spec, rng):
    """The short crop: above a hairline that runs round the head, off the ears; thinner
    towards its edge, which wavers a few millimetres."""
    x, y, z = p[..., 0], p[..., 1], p[..., 2]
    angle = np.degrees(np.abs(np.arctan2(x, z - 1.0)))
    line = np.interp(angle, spec["angles_deg"], spec["heights"]) + 0.12 * _waves(p, rng, 16, 1.2)
    hair = _step(line - spec["blend"], line + spec["blend"], y) ** 0.7
    ear = _step(spec["ear_x"] - 0.3, spec["ear_x"] + 0.3, np.abs(x)) * \
        _step(spec["ear_below_y"] + 0.5, spec["ear_below_y"] - 0.5, y) * _step(-3.0, -1.0, z)
    return hair * (1.0 - ear)


def _brows(p, eyes, spec):
    out = np.zeros(p.shape[:-1])
    for centre, *_ in eyes.values():
        side = np.sign(centre[0])
        along = (side * p[..., 0] - spec["inner_x"]) / (spec["outer_x"] - spec["inner_x"])
        a = np.clip(along, 0.0, 1.0)
        arc = centre[1] + spec["above_eye"] + spec["arch"] * np.sin(np.pi * a * 0.85) - 0.3 * a
        half = spec["half_width"] * (1.0 - 0.55 * a)
        band = _step(1.0, 0.5, np.abs(p[..., 1] - arc) / half)
        ends = _step(-0.08, 0.05, along) * _step(1.05, 0.85, along)
        out = np.maximum(out, band * ends * _step(centre[2] - 2.0, centre[2] - 0.5, p[..., 2]))
    return out


def skin_image(head, params) -> np.ndarray:
    """The face and scalp atlas (ICT's tiles 0 and 1 side by side), display RGB in 0..1."""
    paint = params["paint"]
    face = head.parts["Face"]
    region = np.eye(4)[head.regions]
    width, height = params["texture_sizes"]["skin"]
    baked = bake_attributes(face, np.hstack([face.points, region, _lid_margin(face, head)]),
                            width, height)
    p, reg, lid = baked[..., :3], baked[..., 3:7], baked[..., 7]
    rng = np.random.default_rng(paint["seed"])
    img = np.broadcast_to(np.asarray(paint["skin"], float), p.shape).copy()
    img *= (1.0 + paint["tone_noise"] * _waves(p, rng, 48, 8.0)
            + 0.5 * paint["tone_noise"] * _waves(p, rng, 48, 2.5))[..., None]
    x, y, z = p[..., 0], p[..., 1], p[..., 2]
    marks = head.landmarks
    front = _step(2.0, 6.0, z)
    for sx in (1.0, -1.0):
        cheek = np.exp(-(((x - 4.6 * sx) / 2.0) ** 2 + ((y + 0.8) / 1.8) ** 2))
        img = _mix(img, paint["blush"], 0.35 * cheek * front)
    tip = marks["noseTip"]
    nose = np.exp(-(((x - tip[0]) / 1.2) ** 2 + ((y - tip[1]) / 1.5) ** 2)) * _step(9.0, 11.5, z)
    img = _mix(img, paint["blush"], 0.4 * nose)
    ears = _step(6.2, 7.2, np.abs(x)) * _step(-4.5, -2.5, y) * _step(5.0, 3.0, y)
    img = _mix(img, paint["blush"], 0.3 * ears)
    chin_y = marks["chin"][1]
    beard = _step(chin_y - 3.0, chin_y - 1.0, y) * _step(marks["noseTip"][1] - 1.0,
                                                        marks["noseTip"][1] - 2.0, y)
    beard *= _step(-1.0, 3.0, z) * _step(7.2, 5.5, np.abs(x))
    img = _mix(img, paint["stubble"], 0.3 * beard)
    img = _mix(img, paint["brow"], 0.85 * _brows(p, head.eyes, paint["brows"]))
    img = _mix(img, paint["hair"], 0.92 * _hair(p, paint["hairline"], rng))
    img = _mix(img, paint["lash"], 0.8 * lid)
    lips = _lips(p, marks, paint["lips"]) * (reg[..., 0] + reg[..., 2])
    img = _mix(img, paint["lip"], lips)
    img = _mix(img, paint["mouth"], reg[..., 2] * _step(0.2, 0.8, 1.0 - lips))
    img = _mix(img, paint["socket"], reg[..., 3])
    return np.clip(img, 0.0, 1.0)


def _lid_margin(face, head) -> np.ndarray:
    """(N, 1): 1 on the skin points next to the eye sockets above each eye's centre, where
    the lashes grow, fading below it (the lower lashes are thinner)."""
    sockets = head.regions == 3
    tri = face.triangles()
    touch = np.zeros(len(face.points), dtype=bool)
    hit = sockets[tri].any(1) & ~sockets[tri].all(1)
    touch[np.unique(tri[hit])] = True
    touch &= ~sockets
    y = face.points[:, 1]
    eye_y = np.array([e[0][1] for e in head.eyes.values()]).mean()
    return (touch * (0.35 + 0.65 * _step(eye_y - 0.2, eye_y + 0.3, y)))[:, None]


def mouth_image(head, params) -> np.ndarray:
    """Gums and tongue: gum pink near the teeth, the tongue's redder pink elsewhere."""
    from scipy.spatial import cKDTree

    paint = params["paint"]
    part = head.parts["GumsTongue"]
    teeth = np.vstack([head.parts["UpperTeeth"].points, head.parts["LowerTeeth"].points])
    near = cKDTree(teeth).query(part.points)[0]
    width, height = params["texture_sizes"]["mouth"]
    baked = bake_attributes(part, near[:, None], width, height)[..., 0]
    gum = _step(paint["gums_near_teeth_cm"] + 0.15, paint["gums_near_teeth_cm"] - 0.05, baked)
    img = np.broadcast_to(np.asarray(paint["tongue"], float), baked.shape + (3,)).copy()
    return np.clip(_mix(img, paint["gums"], gum), 0.0, 1.0)


def iris_image(head, params) -> np.ndarray:
    """The iris ball: pupil, iris with radial fibres and a dark limbus, white beyond, at the
    radii where ICT's pupil, iris and eye-white meet; drawn from the left eye (the right
    eye shares ICT's UV layout)."""
    spec = params["paint"]["iris"]
    part = head.parts["IrisLeft"]
    centre, axis, pupil, iris = head.eyes["Left"]
    rel = part.points - centre
    ref = np.cross(axis, [0.0, 1.0, 0.0])
    ref /= np.linalg.norm(ref)
    along = rel @ axis
    radial = np.linalg.norm(rel - np.outer(along, axis), axis=1)
    radial = np.where(along > 0, radial, 2.0 * iris)  # the back of the ball is white
    phi = np.arctan2(rel @ np.cross(axis, ref), rel @ ref)
    width, height = params["texture_sizes"]["iris"]
    baked = bake_attributes(part, np.stack([radial, np.cos(phi), np.sin(phi)], 1), width, height)
    rr, ph = baked[..., 0], np.arctan2(baked[..., 2], baked[..., 1])
    r = np.clip((rr - pupil) / (iris - pupil), 0.0, 1.0)
    rng = np.random.default_rng(params["paint"]["seed"])
    fibres = sum(np.cos(k * ph + rng.uniform(0, 2 * np.pi)) for k in rng.integers(18, 70, 12))
    img = _mix(np.broadcast_to(np.asarray(spec["inner"], float), rr.shape + (3,)).copy(),
               spec["outer"], r ** 0.8)
    img *= (1.0 + spec["fibres"] * fibres / 4.0)[..., None]
    img = _mix(img, spec["limbus"], _step(0.75, 1.0, r))
    img = _mix(img, spec["white"], _step(iris, iris * 1.06, rr))
    img = _mix(img, spec["pupil"], _step(pupil * 1.08, pupil * 0.92, rr))
    return np.clip(img, 0.0, 1.0)


def write_textures(head, params: dict, folder: Path) -> None:
    """Write every textured look's image where its material points (relative to ``folder``)."""
    images = {"Skin": skin_image, "GumsTongue": mouth_image, "Iris": iris_image}
    for look, spec in params["looks"].items():
        if "texture" in spec:
            write_texture(images[look](head, params), Path(folder) / spec["texture"])
