"""AU weight tracks as JSON: the exact frame rate, frames, times, weights, phonemes, landmarks, joints."""

from __future__ import annotations

import json

import numpy as np

from ..framerate import format_fps

NAME = "json"


def phonemes(tracks) -> list[dict]:
    """The tracks' phonemes with their times, viseme, stress and word."""
    if tracks.utterance is None:
        return []
    out = []
    for i, p in enumerate(tracks.utterance.phones):
        item = {"symbol": p.symbol, "start": round(p.start, 9), "end": round(p.end, 9),
                "viseme": tracks.viseme_of[i] if i < len(tracks.viseme_of) else None}
        if p.stress is not None:
            item["stress"] = p.stress
        if p.word is not None:
            item["word"] = p.word
        out.append(item)
    return out


def joints(tracks) -> dict:
    """The head motion: per frame a rotation per joint, on top of its rest pose, as
    (w, x, y, z) quaternions, and the whole head's rotation vector in degrees."""
    motion = tracks.joints
    wxyz = np.round(np.asarray(motion.rotations, np.float64)[..., [3, 0, 1, 2]], 7)
    return {"names": list(motion.joint_names), "quaternion": ["w", "x", "y", "z"],
            "rotations": wxyz.tolist(), "axes": ["pitch", "yaw", "roll"],
            "angles_deg": np.round(np.asarray(motion.angles, np.float64), 6).tolist()}


def to_dict(tracks) -> dict:
    """The tracks as a JSON-ready dict."""
    fps = tracks.fps
    return {
        "fps": float(fps) if fps.denominator != 1 else fps.numerator,
        "fps_rational": [fps.numerator, fps.denominator],
        "fps_label": format_fps(fps),
        "start_frame": tracks.start_frame,
        "method": tracks.method,
        "action_units": list(tracks.au_names),
        "frames": tracks.frames.tolist(),
        "times": [round(float(t), 9) for t in tracks.times],
        "weights": np.round(tracks.weights.astype(np.float64), 6).tolist(),
        "phonemes": phonemes(tracks),
        "landmarks": [lm.to_dict() for lm in tracks.landmarks],
        **({"joints": joints(tracks)} if tracks.joints is not None else {}),
    }


def to_text(tracks) -> str:
    """The tracks as indented JSON text."""
    return json.dumps(to_dict(tracks), indent=1) + "\n"
