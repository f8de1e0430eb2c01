"""Head motion as joint rotations: a seeded idle sway plus nods on accents, bounded and smooth."""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from ..utterance import Utterance
from .brows import accents

AXES = ("pitch", "yaw", "roll")  # about the joint's X (positive: face down), Y and Z

__all__ = ["JointMotion", "head_angles", "joint_motion", "quaternions", "rotation_angles"]


@dataclass
class JointMotion:
    """Time-sampled local rotations of some skeleton joints, one sample a frame.

    ``rotations`` is (frames, joints, 4) float32 quaternions stored (x, y, z, w), the
    memory order of Gf.Quatf (and scipy's); each is a rotation about the joint's own
    origin, on top of its rest transform. ``angles`` (frames, 3) is the whole head's
    rotation vector in degrees (pitch, yaw, roll), kept for plots and checks.
    """

    joint_names: list[str]
    rotations: np.ndarray
    angles: np.ndarray

    def __len__(self) -> int:
        return len(self.rotations)

    def select(self, names: list[str]) -> JointMotion:
        """Only the joints named (in this motion's order); e.g. those a skeleton has."""
        keep = [i for i, n in enumerate(self.joint_names) if n in names]
        return JointMotion([self.joint_names[i] for i in keep], self.rotations[:, keep],
                           self.angles)


def quaternions(rotvec_deg: np.ndarray) -> np.ndarray:
    """(…, 3) rotation vectors in degrees -> (…, 4) unit quaternions (x, y, z, w)."""
    v = np.radians(np.asarray(rotvec_deg, dtype=np.float64))
    angle = np.linalg.norm(v, axis=-1, keepdims=True)
    # sin(a/2)/a -> 1/2 as a -> 0; the series keeps tiny angles exact
    k = np.where(angle > 1e-8, np.sin(0.5 * angle) / np.where(angle > 1e-8, angle, 1.0),
                 0.5 - angle ** 2 / 48.0)
    return np.concatenate([v * k, np.cos(0.5 * angle)], axis=-1)


def rotation_angles(q: np.ndarray) -> np.ndarray:
    """Rotation angle in degrees of unit quaternions (x, y, z, w)."""
    q = np.asarray(q, dtype=np.float64)
    return np.degrees(2.0 * np.arctan2(np.linalg.norm(q[..., :3], axis=-1), np.abs(q[..., 3])))


def _pulse(u: np.ndarray) -> np.ndarray:
    """0 at u <= 0 and u >= 1, 1 at u = 1/2, with zero slope at both ends."""
    inside = (u > 0) & (u < 1)
    return np.where(inside, 0.5 * (1.0 - np.cos(2.0 * np.pi * np.clip(u, 0, 1))), 0.0)


def _limit(angles: np.ndarray, max_angle: float, max_step: float,
           previous: np.ndarray | None = None) -> np.ndarray:
    """Clamp the rotation to ``max_angle`` degrees, then its change a frame to ``max_step``;
    ``previous`` is the limited rotation of the frame before the first (a stream's)."""
    out = angles.copy()
    norm = np.linalg.norm(out, axis=1, keepdims=True)
    out *= np.minimum(1.0, max_angle / np.maximum(norm, 1e-12))
    last = None if previous is None else np.asarray(previous, dtype=np.float64)
    for i in range(len(out)):  # a slew limiter: a sequential scan, cheap at frame counts
        if i > 0:
            last = out[i - 1]
        if last is None:
            continue
        step = out[i] - last
        size = float(np.linalg.norm(step))
        if size > max_step:
            out[i] = last + step * (max_step / size)
    return out


def sway_phases(params: dict, rng: np.random.Generator) -> list[np.ndarray]:
    """The seeded phases of the idle sway, one array an axis, drawn in axis order."""
    return [rng.uniform(0.0, 2.0 * np.pi, size=len(params["sway"][name]["frequencies"]))
            for name in AXES]


def raw_angles(times: np.ndarray, phases: list[np.ndarray], nodding: list, params: dict,
               expressiveness: float) -> np.ndarray:
    """(frames, 3) sway + nods on the accents ``nodding`` (in time order), x expressiveness,
    before the limits; a nod away from ``times`` adds nothing."""
    out = np.zeros((len(times), 3))
    for axis, name in enumerate(AXES):
        spec = params["sway"][name]
        freqs = spec["frequencies"]
        for f, phase in zip(freqs, phases[axis]):
            out[:, axis] += spec["amplitude"] / len(freqs) * np.sin(2 * np.pi * f * times + phase)
    nod = params["nod"]
    for phone in nodding:
        centre = phone.mid - nod["lead"]  # the head leads the voice
        u = (times - (centre - 0.5 * nod["duration"])) / nod["duration"]
        out[:, 0] += nod["amplitude"] * _pulse(u)
    out *= expressiveness
    return out


def head_angles(times: np.ndarray, fps: Fraction, utterance: Utterance | None, params: dict,
                expressiveness: float, rng: np.random.Generator, nods: bool = True) -> np.ndarray:
    """(frames, 3) head rotation vector in degrees: sway + nods, bounded and rate-limited.

    The sway is a sum of slow sines per axis with seeded phases, scaled so it never
    exceeds the axis amplitude; a nod is a raised-cosine dip of the face centred on an
    accented vowel. Both scale with ``expressiveness``.
    """
    phases = sway_phases(params, rng)
    nodding = accents(utterance, 1, params["nod"]["min_gap"]) if nods else []
    out = raw_angles(times, phases, nodding, params, expressiveness)
    return _limit(out, params["max_angle"], max_step(params, fps))


def max_step(params: dict, fps: Fraction) -> float:
    """The largest change of the head's rotation a frame, in degrees."""
    return params["max_speed"] * fps.denominator / fps.numerator


def joint_motion(angles: np.ndarray, params: dict) -> JointMotion:
    """Share the head's rotation among the joints (neck and head) by their weights.

    The shares rotate about parallel axes, so composed down the chain they add up to the
    whole rotation exactly.
    """
    names = list(params["joints"])
    shares = np.array([params["joints"][n] for n in names], dtype=np.float64)
    rotations = quaternions(angles[:, None, :] * shares[None, :, None])
    # rounded so float noise does not reach the layer: the same seed writes the same bytes
    return JointMotion(names, np.round(rotations, 7).astype(np.float32), np.round(angles, 6))
