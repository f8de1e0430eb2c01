"""Tracks -> a sparse USD layer: a SkelAnimation of blendshape weights over a head's Skeleton."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from pxr import Sdf, Tf, Vt

from ..atomic import atomic_path
from ..errors import DivisemeError, StageError
from ..tracks import Tracks
from .diagnostics import held_diagnostics, write_failure
from .schema import apply_speech_spec

ANIM_NAME = "SpeechAnim"
#: customData key path on blendShapeWeights: "landmarks" when its samples are keys, not frames
KEYS_DATA = "diviseme:keys"
LAYER_SUFFIXES = (".usda", ".usdc", ".usd")

__all__ = ["ANIM_NAME", "KEYS_DATA", "build_anim_layer", "write_anim_layer", "save_layer", "set_timing"]


def set_timing(layer: Sdf.Layer, tracks: Tracks) -> None:
    """Frame rate and frame range as layer metadata: time code = frame number."""
    fps = float(tracks.fps)
    layer.timeCodesPerSecond = fps
    layer.framesPerSecond = fps
    layer.startTimeCode = float(tracks.start_frame)
    layer.endTimeCode = float(tracks.end_frame)


def _prepend_api(spec: Sdf.PrimSpec, api: str) -> None:
    ops = spec.GetInfo("apiSchemas") if spec.HasInfo("apiSchemas") else Sdf.TokenListOp()
    if api not in ops.prependedItems:
        ops.prependedItems = [*ops.prependedItems, api]
        spec.SetInfo("apiSchemas", ops)


def build_anim_layer(
    tracks: Tracks,
    *,
    skeleton: str = "/Head/Skel",
    shape_names: list[str] | None = None,
    weights: np.ndarray | None = None,
    text: str | None = None,
    audio_prim: str | None = None,
    database_prim: str | None = None,
    add_binding_api: bool = False,
    anim_name: str = ANIM_NAME,
    joint_rest=None,
    keys: tuple[np.ndarray, np.ndarray] | None = None,
) -> Sdf.Layer:
    """An anonymous layer holding only overs down to ``skeleton`` and a new SkelAnimation.

    ``shape_names``/``weights`` (frames x shapes) default to the tracks' AUs; a mapped head
    passes its own shape names and mapped weights. The one opinion on the asset's prims is
    the Skeleton's ``skel:animationSource`` (and, when the asset lacks it, the
    SkelBindingAPI that property belongs to). One sample a frame, time code = frame.
    With ``tracks.joints`` (head motion) and the skeleton's rest pose ``joint_rest``
    (diviseme.usd.joints.skeleton_rest) the joints' rotations are written too.
    ``keys`` (time codes, rows; diviseme.usd.keys.landmark_keys) replaces the frame
    samples of the weights with keys at those time codes.
    """
    names = list(tracks.au_names if shape_names is None else shape_names)
    if weights is None:  # rounded to 1e-6 so float noise (1e-15) does not reach the file
        weights = np.round(np.asarray(tracks.weights, dtype=np.float64), 6)
    values = np.ascontiguousarray(weights, dtype=np.float32)
    if values.shape != (len(tracks.times), len(names)):
        raise StageError(f"weights have shape {values.shape}; expected "
                         f"({len(tracks.times)}, {len(names)}) for {len(names)} shapes")
    skel_path = Sdf.Path(skeleton)
    if not skel_path.IsAbsolutePath() or not skel_path.IsPrimPath():
        raise StageError(f"{skeleton!r} is not an absolute prim path")
    anim_path = skel_path.AppendChild(anim_name)
    layer = Sdf.Layer.CreateAnonymous("anim.usda")
    with Sdf.ChangeBlock():
        set_timing(layer, tracks)
        layer.defaultPrim = skel_path.GetPrefixes()[0].name
        skel_spec = Sdf.CreatePrimInLayer(layer, skel_path)  # overs all the way down
        if add_binding_api:
            _prepend_api(skel_spec, "SkelBindingAPI")
        source = Sdf.RelationshipSpec(skel_spec, "skel:animationSource", False)
        source.targetPathList.explicitItems = [anim_path]

        anim = Sdf.PrimSpec(skel_spec, anim_name, Sdf.SpecifierDef, "SkelAnimation")
        shapes = Sdf.AttributeSpec(anim, "blendShapes", Sdf.ValueTypeNames.TokenArray,
                                   Sdf.VariabilityUniform)
        shapes.default = Vt.TokenArray(names)
        weight_spec = Sdf.AttributeSpec(anim, "blendShapeWeights", Sdf.ValueTypeNames.FloatArray)
        apply_speech_spec(anim, tracks, text if text else None, database=database_prim,
                          audio=audio_prim)
        attr_path = weight_spec.path
        frames = tracks.frames.astype(np.float64).tolist()
        # one Sdf call a frame (all shapes at once): no Usd notices, no per-AU calls
        samples = zip(frames, values) if keys is None else _key_rows(keys, len(names))
        if keys is not None:  # validators and retime read the samples as keys, not frames
            weight_spec.SetInfo("customData", {"diviseme": {"keys": "landmarks"}})
        for frame, row in samples:
            layer.SetTimeSample(attr_path, frame, Vt.FloatArray.FromNumpy(row))
        if getattr(tracks, "joints", None) is not None and joint_rest is not None:
            from .joints import author_joint_motion

            author_joint_motion(layer, anim_path, frames, tracks.joints, joint_rest)
    return layer


def _key_rows(keys, width: int):
    codes, rows = keys
    rows = np.ascontiguousarray(rows, dtype=np.float32)
    if rows.shape != (len(codes), width):
        raise StageError(f"keys have shape {rows.shape}; expected ({len(codes)}, {width})")
    return zip(np.asarray(codes, dtype=np.float64).tolist(), rows)


def export_to(layer: Sdf.Layer, tmp: str | os.PathLike, target: str | os.PathLike) -> None:
    """Export ``layer`` to the temporary file ``tmp`` of ``target``; USD's own complaints
    become one write failure naming ``target``."""
    with held_diagnostics() as usd:
        try:
            ok = layer.Export(str(tmp))
        except Tf.ErrorException as exc:
            raise write_failure(str(exc), target) from None
        if not ok:
            raise write_failure(usd.said(), target)


def save_layer(layer: Sdf.Layer, target: str | os.PathLike) -> Path:
    """Export a layer to ``target`` atomically; .usda text or .usdc crate by extension.

    A layer already open at ``target`` in this process is reloaded, so a stage opened
    afterwards sees the new file rather than the registry's cached copy.
    """
    target = Path(target)
    if target.suffix.lower() not in LAYER_SUFFIXES:
        raise StageError(f"a USD layer must end in {', '.join(LAYER_SUFFIXES)}", str(target))
    try:
        with atomic_path(target) as tmp:
            export_to(layer, tmp, target)
    except StageError:
        raise
    except DivisemeError as exc:
        raise StageError(exc.message, exc.where or str(target)) from None
    cached = Sdf.Layer.Find(str(target))
    if cached is not None:
        cached.Reload(True)
    return target


def write_anim_layer(tracks: Tracks, target: str | os.PathLike, **options) -> Path:
    """Build the animation layer (see build_anim_layer) and write it atomically."""
    return save_layer(build_anim_layer(tracks, **options), target)
