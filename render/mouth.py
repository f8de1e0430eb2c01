"""The mouth's rectangle on a frame: the posed lip landmarks projected by the shot's camera."""

from __future__ import annotations

import numpy as np

from diviseme.errors import InputError


def region_settings() -> dict:
    """render/quality.json's ``mouth_region``: the landmarks that bound the mouth and the
    margin around them, as a fraction of the mouth's projected width."""
    from diviseme.datafiles import load_json
    from diviseme.errors import DatabaseError

    from .quality import PRESETS_PATH, SCHEMA

    entry = load_json(PRESETS_PATH, SCHEMA).get("mouth_region")
    where = f"{PRESETS_PATH}: mouth_region"
    if not isinstance(entry, dict) or not entry.get("landmarks"):
        raise DatabaseError("mouth_region must name its landmarks", where)
    margin = entry.get("margin", 0.0)
    if not isinstance(margin, (int, float)) or isinstance(margin, bool) or margin < 0:
        raise DatabaseError(f"margin must be a number >= 0, not {margin!r}", where)
    return {"landmarks": [str(n) for n in entry["landmarks"]], "margin": float(margin)}


def pixel_box(pixels: np.ndarray, width: int, height: int,
              margin: float) -> tuple[int, int, int, int] | None:
    """(column, row, columns, rows) of the pixels around projected points (column, row):
    their bounds grown on every side by ``margin`` times their width, widened to whole
    pixels and clipped to the frame; None when none of it is on the frame."""
    pixels = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
    if not len(pixels) or not np.isfinite(pixels).all():
        raise InputError("the mouth's landmarks do not project onto the frame (behind the "
                         "camera, or none given)")
    lo, hi = pixels.min(0), pixels.max(0)
    grow = margin * (hi[0] - lo[0])
    x0, y0 = np.floor(lo - grow).astype(int)
    x1, y1 = np.ceil(hi + grow).astype(int)
    x0, y0 = max(x0, 0), max(y0, 0)
    x1, y1 = min(x1, width), min(y1, height)
    if x1 <= x0 or y1 <= y0:
        return None
    return int(x0), int(y0), int(x1 - x0), int(y1 - y0)


def box_mask(box: tuple[int, int, int, int] | None, width: int, height: int) -> np.ndarray:
    """The (height, width) boolean mask of a pixel box (all False for None)."""
    mask = np.zeros((height, width), dtype=bool)
    if box is not None:
        x, y, w, h = box
        mask[y:y + h, x:x + w] = True
    return mask


def mouth_box(shot, frame: float, width: int, height: int) -> tuple[int, int, int, int] | None:
    """The mouth's pixel box on ``shot``'s (a render.scene.ShotScene) frame: its lip
    landmarks posed at ``frame`` and projected by the shot's view; None for a head without
    them or a mouth off the frame."""
    from pxr import Usd

    from diviseme.usd.framing import face_marks

    from .camera import project

    settings = region_settings()
    tc = Usd.TimeCode(frame)
    posed = {item.mesh.path: shot.poser.world_points(item.mesh.path, tc) for item in shot.items}
    marks, _ = face_marks(shot.stage, shot.stage.GetPseudoRoot(), posed)
    points = [marks[n] for n in settings["landmarks"] if n in marks]
    if not points:
        return None
    m = shot.to_render
    render_points = np.asarray(points) @ m[:3, :3] + m[3, :3]
    _, _, forward = shot.view.basis()
    if ((render_points - shot.view.origin) @ forward <= 0).any():
        return None  # a landmark behind the camera does not project
    return pixel_box(project(shot.view, render_points, width, height), width, height,
                     settings["margin"])
