"""The living head read back from a shot: its non-speech AU weights and head rotation a frame."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pxr import Usd, UsdSkel

from ..motion.emotion import default_emotion_set
from .joints import skeleton_rest

__all__ = ["StageMotion", "read_stage_motion", "rotation_vectors"]


@dataclass
class StageMotion:
    """What a SkelAnimation holds of the living head at some frames.

    ``weights`` (frames, shapes) are the animation's weights of ``shape_names``; ``angles``
    (frames, 3) is the head's rotation vector in degrees (pitch, yaw, roll), the sum of the
    joints' rotations away from their rest pose (diviseme turns them about parallel axes,
    so the sum is the whole head's), None when the animation has no joint rotations.
    """

    frames: list[int]
    shape_names: list[str]
    weights: np.ndarray
    joint_names: list[str]
    angles: np.ndarray | None

    @property
    def empty(self) -> bool:
        return not self.shape_names and self.angles is None


def rotation_vectors(q: np.ndarray) -> np.ndarray:
    """(…, 4) unit quaternions (x, y, z, w) -> (…, 3) rotation vectors in degrees."""
    q = np.asarray(q, dtype=np.float64)
    q = np.where(q[..., 3:] < 0, -q, q)  # the short way round
    sin_half = np.linalg.norm(q[..., :3], axis=-1, keepdims=True)
    angle = 2.0 * np.arctan2(sin_half, q[..., 3:])
    scale = np.where(sin_half > 1e-12, angle / np.where(sin_half > 1e-12, sin_half, 1.0), 2.0)
    return np.degrees(q[..., :3] * scale)


def _conjugate(q: np.ndarray) -> np.ndarray:
    return np.concatenate([-q[..., :3], q[..., 3:]], axis=-1)


def _multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    av, aw = a[..., :3], a[..., 3:]
    bv, bw = b[..., :3], b[..., 3:]
    return np.concatenate([aw * bv + bw * av + np.cross(av, bv),
                           aw * bw - np.sum(av * bv, axis=-1, keepdims=True)], axis=-1)


def read_stage_motion(stage: Usd.Stage, animation: str, skeleton: str | None,
                      frames: list[int], shape_names: list[str] | None = None) -> StageMotion:
    """The living head of the SkelAnimation at ``animation`` at ``frames``.

    ``shape_names`` (default: the bundled emotion set's AUs) are the shapes looked for;
    only those the animation has are returned. The joints' rest rotations come from the
    Skeleton at ``skeleton`` (identity when it has none).
    """
    anim = UsdSkel.Animation(stage.GetPrimAtPath(animation))
    wanted = shape_names if shape_names is not None else default_emotion_set().shape_names
    order = [str(n) for n in (anim.GetBlendShapesAttr().Get() or [])] if anim else []
    columns = [order.index(n) for n in wanted if n in order]
    names = [order[c] for c in columns]
    weights = np.zeros((len(frames), len(names)))
    joints: list[str] = []
    angles = None
    if anim and names:
        attr = anim.GetBlendShapeWeightsAttr()
        for i, frame in enumerate(frames):
            values = np.asarray(attr.Get(Usd.TimeCode(frame)) or [], dtype=np.float64)
            if len(values) == len(order):
                weights[i] = values[columns]
    rotations = anim.GetRotationsAttr() if anim else None
    if rotations is not None and rotations.HasAuthoredValue():
        joints = [str(j) for j in (anim.GetJointsAttr().Get() or [])]
        rest = skeleton_rest(stage, skeleton) if skeleton else None
        rest_q = np.tile([0.0, 0.0, 0.0, 1.0], (len(joints), 1))
        if rest is not None:
            for j, name in enumerate(joints):
                if name in rest.names:
                    rest_q[j] = rest.rotations[rest.names.index(name)]
        angles = np.zeros((len(frames), 3))
        for i, frame in enumerate(frames):
            q = np.asarray(rotations.Get(Usd.TimeCode(frame)) or [], dtype=np.float64)
            if q.shape == (len(joints), 4):
                # each sample is q_rest * q_motion (diviseme.usd.joints)
                angles[i] = rotation_vectors(_multiply(_conjugate(rest_q), q)).sum(axis=0)
    return StageMotion(list(frames), names, weights, joints, angles)
