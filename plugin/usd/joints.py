"""Joint motion on a SkelAnimation: a skeleton's rest pose in, Sdf joint attributes out."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pxr import Sdf, Usd, UsdSkel, Vt

from ..motion.head_motion import JointMotion

__all__ = ["JointRest", "skeleton_rest", "author_joint_motion"]


@dataclass(frozen=True)
class JointRest:
    """A skeleton's joints and their rest transforms, decomposed as UsdSkel stores them."""

    names: tuple[str, ...]
    translations: np.ndarray  # (J, 3) float32
    rotations: np.ndarray  # (J, 4) float32, (x, y, z, w)
    scales: np.ndarray  # (J, 3) float16


def skeleton_rest(stage: Usd.Stage | str | Path, skeleton: str) -> JointRest | None:
    """The rest pose of the Skeleton at ``skeleton``; None when it has no usable one."""
    if not isinstance(stage, Usd.Stage):
        stage = Usd.Stage.Open(str(stage))
    skel = UsdSkel.Skeleton(stage.GetPrimAtPath(skeleton))
    if not skel:
        return None
    names = [str(j) for j in (skel.GetJointsAttr().Get() or [])]
    rest = skel.GetRestTransformsAttr().Get()
    if not names or rest is None or len(rest) != len(names):
        return None
    decomposed = UsdSkel.DecomposeTransforms(rest)
    if not decomposed:
        return None
    t, r, s = decomposed
    return JointRest(tuple(names), np.array(t, dtype=np.float32).reshape(-1, 3),
                     np.array(r, dtype=np.float32).reshape(-1, 4),
                     np.array(s, dtype=np.float16).reshape(-1, 3))


def _multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton products a*b of (…, 4) quaternions stored (x, y, z, w)."""
    av, aw = a[..., :3], a[..., 3:]
    bv, bw = b[..., :3], b[..., 3:]
    vec = aw * bv + bw * av + np.cross(av, bv)
    real = aw * bw - np.sum(av * bv, axis=-1, keepdims=True)
    return np.concatenate([vec, real], axis=-1)


def author_joint_motion(layer: Sdf.Layer, anim_path: Sdf.Path, frames: list[float],
                        motion: JointMotion, rest: JointRest) -> list[str]:
    """Author ``joints``, rest ``translations``/``scales`` and time-sampled ``rotations``.

    Only the motion's joints the skeleton has are written (UsdSkel maps an animation's
    joints onto the skeleton's by name); each rotation is the rest rotation followed by
    the motion expressed in the joint's rest frame (q_rest * q_motion). Sdf only, so it runs inside the writer's change
    block. Returns the joints written (none: nothing authored).
    """
    motion = motion.select(list(rest.names))
    if not motion.joint_names:
        return []
    index = [rest.names.index(n) for n in motion.joint_names]
    anim = layer.GetPrimAtPath(anim_path)
    specs = [("joints", Sdf.ValueTypeNames.TokenArray, Sdf.VariabilityUniform),
             ("translations", Sdf.ValueTypeNames.Float3Array, Sdf.VariabilityVarying),
             ("scales", Sdf.ValueTypeNames.Half3Array, Sdf.VariabilityVarying),
             ("rotations", Sdf.ValueTypeNames.QuatfArray, Sdf.VariabilityVarying)]
    attrs = {name: Sdf.AttributeSpec(anim, name, type_name, variability)
             for name, type_name, variability in specs}
    attrs["joints"].default = Vt.TokenArray(motion.joint_names)
    attrs["translations"].default = Vt.Vec3fArray.FromNumpy(rest.translations[index])
    attrs["scales"].default = Vt.Vec3hArray.FromNumpy(rest.scales[index])
    rotations = _multiply(rest.rotations[index][None].astype(np.float64),
                          motion.rotations.astype(np.float64))
    rotations = np.ascontiguousarray(np.round(rotations, 7), dtype=np.float32)
    path = attrs["rotations"].path
    for frame, row in zip(frames, rotations):
        layer.SetTimeSample(path, frame, Vt.QuatfArray.FromNumpy(row))
    return list(motion.joint_names)
