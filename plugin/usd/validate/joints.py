"""Validator for joint motion on a SkelAnimation: unit quaternions, bounded and smooth."""

from __future__ import annotations

import numpy as np

from ...motion.parameters import default_motion_parameters
from .findings import Finding, error, warning

UNIT_TOLERANCE = 1e-3
ANGLE_TOLERANCE = 0.05  # degrees: float32 storage and rounding

__all__ = ["check_joint_motion"]


def _angles(q: np.ndarray) -> np.ndarray:
    return np.degrees(2.0 * np.arctan2(np.linalg.norm(q[..., :3], axis=-1), np.abs(q[..., 3])))


def _relative(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle (degrees) of a^-1 * b, quaternions (x, y, z, w)."""
    av, aw = -a[..., :3], a[..., 3:]
    bv, bw = b[..., :3], b[..., 3:]
    vec = aw * bv + bw * av + np.cross(av, bv)
    real = aw * bw - np.sum(av * bv, axis=-1, keepdims=True)
    return _angles(np.concatenate([vec, real], axis=-1))


def _rest_rotations(prim, joints: list[str]) -> np.ndarray | None:
    """Rest rotations of ``joints`` from the Skeleton the animation sits under, if any."""
    from pxr import UsdSkel

    skel = UsdSkel.Skeleton(prim.GetParent())
    if not skel:
        return None
    names = [str(j) for j in (skel.GetJointsAttr().Get() or [])]
    rest = skel.GetRestTransformsAttr().Get()
    if rest is None or len(rest) != len(names) or not set(joints) <= set(names):
        return None
    decomposed = UsdSkel.DecomposeTransforms(rest)
    if not decomposed:
        return None
    r = np.array(decomposed[1], dtype=np.float64).reshape(-1, 4)
    return r[[names.index(j) for j in joints]]


def check_joint_motion(prim) -> list[Finding]:
    """Rotations a finite unit quaternion per joint at every sample (error). On diviseme's
    own animations (DivisemeSpeechAPI) also: within the documented max_angle of the rest
    pose and no frame-to-frame jump above max_speed / fps (warnings)."""
    from pxr import UsdSkel

    from ..schema import SPEECH_API

    anim = UsdSkel.Animation(prim)
    attr = anim.GetRotationsAttr()
    if not attr or not attr.HasAuthoredValue():
        return []
    joints = [str(j) for j in (anim.GetJointsAttr().Get() or [])]
    times = attr.GetTimeSamples() or [None]
    samples = []
    for t in times:
        value = attr.Get(t) if t is not None else attr.Get()
        q = np.array([[*v.GetImaginary(), v.GetReal()] for v in (value or [])], dtype=np.float64)
        where = f"{attr.GetPath()} at {t:g}" if t is not None else str(attr.GetPath())
        if len(q) != len(joints):
            return [error("RotationCount", prim, f"{where}: {len(q)} rotations for "
                          f"{len(joints)} joints")]
        if not np.all(np.isfinite(q)):
            return [error("RotationNotFinite", prim, f"{where}: a rotation is not finite")]
        norms = np.linalg.norm(q, axis=1)
        bad = np.flatnonzero(np.abs(norms - 1.0) > UNIT_TOLERANCE)
        if len(bad):
            return [error("RotationNotUnit", prim, f"{where}: joint {joints[bad[0]]} has a "
                          f"quaternion of length {norms[bad[0]]:.4f}; rotations must be unit")]
        samples.append(q)
    if not prim.HasAPI(SPEECH_API):
        return []
    findings: list[Finding] = []
    limits = default_motion_parameters()["head_motion"]
    q = np.array(samples)  # (T, J, 4)
    rest = _rest_rotations(prim, joints)
    if rest is not None:
        worst = _relative(np.broadcast_to(rest, q.shape), q).max(axis=0)
        for j in np.flatnonzero(worst > limits["max_angle"] + ANGLE_TOLERANCE):
            findings.append(warning("RotationTooLarge", prim, (
                f"joint {joints[j]} turns {worst[j]:.2f} degrees from its rest pose; the head "
                f"motion stays within {limits['max_angle']} (motion.json max_angle)")))
    fps = prim.GetStage().GetTimeCodesPerSecond() or 24.0
    if len(q) > 1 and times[0] is not None:
        steps = np.diff(np.array(times, dtype=np.float64))
        jump = _relative(q[:-1], q[1:]) / np.maximum(steps, 1e-9)[:, None]  # per time code
        limit = limits["max_speed"] / fps
        for j in np.flatnonzero(jump.max(axis=0) > limit + ANGLE_TOLERANCE):
            k = int(np.argmax(jump[:, j]))
            findings.append(warning("RotationJump", prim, (
                f"joint {joints[j]} jumps {jump[k, j]:.2f} degrees a frame at {times[k + 1]:g}; "
                f"the documented limit is {limit:.3f} (max_speed {limits['max_speed']} deg/s "
                f"at {fps:g} fps)")))
    return findings
