"""Blendshape weights as keys at the tracks' landmark times, checked against the frames they replace."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..errors import StageError
from ..tracks import Tracks, interpolate

KEY_MODES = ("frames", "landmarks")
#: largest difference between a keyed curve and the frame samples it stands for
TOLERANCE = 1e-6

__all__ = ["KEY_MODES", "TOLERANCE", "landmark_keys", "sample_keys"]


def sample_keys(codes: np.ndarray, values: np.ndarray, at: np.ndarray) -> np.ndarray:
    """Keys (time codes, rows) evaluated as USD does: linear between keys, held outside."""
    return np.stack([np.interp(at, codes, values[:, j]) for j in range(values.shape[1])],
                    axis=1) if values.shape[1] else np.zeros((len(at), 0))


def landmark_keys(tracks: Tracks, frame_values: np.ndarray,
                  apply: Callable[[np.ndarray], np.ndarray] | None = None,
                  where: str | None = None,
                  names: list[str] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(time codes, values) of keys at the tracks' landmark times and first and last frames.

    The key times come from ``tracks.landmarks`` whatever rule placed them; the values are
    the landmarks' cross-fade (diviseme.tracks.interpolate) at those times, through
    ``apply`` (the head's AU -> shape map). USD interpolates time samples linearly, so
    the keys stand for the frames exactly when the weights are that cross-fade; they are
    checked against ``frame_values`` (frames x shapes) at every frame, and a shot whose
    weights are something else (the living head's emotion and blinks, Cohen & Massaro's
    dominance curves) is refused, naming the first shape and frame that would change.
    """
    if not tracks.landmarks:
        raise StageError(f"the {tracks.method} method gives no landmarks to key; use --keys "
                         "frames", where)
    fps = float(tracks.fps)
    last = float(tracks.times[-1]) if len(tracks.times) else 0.0
    inside = [lm.time for lm in tracks.landmarks if 0.0 < lm.time < last]
    seconds = np.unique(np.round(np.array([0.0, *inside, last], dtype=np.float64), 9))
    values = interpolate(tracks.landmarks, list(tracks.au_names), seconds).astype(np.float64)
    if apply is not None:
        values = np.asarray(apply(values), dtype=np.float64)
    values = values.astype(np.float32)
    codes = tracks.start_frame + seconds * fps
    frames = tracks.frames.astype(np.float64)
    expected = np.asarray(frame_values, dtype=np.float64)
    keyed = sample_keys(codes, values.astype(np.float64), frames)
    if keyed.shape != expected.shape:
        raise StageError(f"keys have shape {keyed.shape}, frames {expected.shape}", where)
    error = np.abs(keyed - expected)
    if error.size and error.max() > TOLERANCE:
        i, j = np.unravel_index(int(np.argmax(error)), error.shape)
        why = "the living head adds emotion, blinks and brows between them" \
            if tracks.method == "diviseme" else \
            f"the {tracks.method} method's curves are not linear between them"
        raise StageError(
            f"landmark keys do not reproduce the animation: shape "
            f"{names[j] if names and j < len(names) else j} would change by "
            f"{error[i, j]:.3g} at frame {int(frames[i])} (keys are linear between landmarks; "
            f"{why}); use --keys frames, or --no-motion for the mouth alone", where)
    return codes, values
