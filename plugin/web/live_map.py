"""How the review page's live mode drives the shot's head: AU weights to its shapes and joints.

`diviseme serve` streams weights by AU name and rotations by head-motion joint. A head
whose blendshapes are named otherwise (ARKit's jawOpen, Blender's jawOpen2 on a second
mesh) was driven through a mapping when the shot was made; the page needs the same gains
to pose it live. They are resolved here as the shot's writer resolved them: the head bound
in the shot stage with the mapping given, else the one its provenance names (a bundled
name, or the file of that name and sha256 beside the shot), else by name or
DivisemeActionUnitAPI.
"""

from __future__ import annotations

import json
from pathlib import Path

from pxr import Sdf, Usd

from ..errors import DivisemeError

__all__ = ["live_map"]


def live_map(stage: Usd.Stage, shot: Path, anim: Usd.Prim,
             mapping: str | None = None) -> tuple[dict | None, str | None]:
    """``({"targets": {shape: [[au, gain], ...]}, "joints": {motion joint: bone}}, None)``,
    or ``(None, note)`` when the head cannot be bound again (live mode then drives shapes
    of the AUs' own names). ``anim``: the SkelAnimation shown (its character's head and
    provenance are used); ``mapping``: the mapping to use (else the shot's own); one that
    does not bind the head raises its error."""
    from ..database import default_database
    from ..usd.binding import bind_head
    from ..usd.mapping import mappable_names
    from .gltf_head import skeleton_of

    explicit = mapping is not None
    if mapping is None:
        mapping, note = _shot_mapping(stage, shot, anim.GetPath())
        if note:
            return None, note
    names = mappable_names(list(default_database().au_names))
    try:
        _, root = skeleton_of(stage, anim)
        binding, shape_map = bind_head(str(shot), names, [], mapping, str(root.GetPath()),
                                       stage=stage)
    except DivisemeError as exc:
        if explicit:  # --mapping that does not fit the head: the user's error, said as one
            raise
        where = f" ({exc.where})" if exc.where else ""
        return None, (f"live mode drives shapes by AU name: the shot's head could not be bound "
                      f"again: {exc.message}{where}")
    targets: dict[str, list[list]] = {}
    for col, shape in enumerate(shape_map.shape_names):
        pairs = [[au, float(shape_map.gains[row, col])]
                 for row, au in enumerate(shape_map.au_names) if shape_map.gains[row, col]]
        if pairs:
            targets[shape] = pairs
    joints: dict[str, str] = {}
    if shape_map.mapping is not None and shape_map.mapping.joints:
        joints = {motion: found.rsplit("/", 1)[-1]
                  for motion, found in shape_map.mapping.joints_on(_joints(stage, binding)).items()}
    return {"targets": targets, "joints": joints, "source": shape_map.source}, None


def _shot_mapping(stage: Usd.Stage, shot: Path,
                  anim: Sdf.Path) -> tuple[str | None, str | None]:
    """The mapping the shot was made with (None: none was), found again: a bundled name, or
    the file of its name beside the shot with the sha256 the provenance holds; else a note.
    A shot names its inputs by file name only, so a studio mapping elsewhere needs --mapping."""
    from ..usd.mapping import bundled_mappings
    from ..usd.placement import file_hash

    found = _provenance(stage, anim)
    if found is None:
        return None, None
    settings, inputs = found
    name = settings.get("mapping")
    if not name:
        return None, None
    recorded = (inputs.get("mapping") or {}).get("hash")
    beside = shot.parent / str(name)
    if beside.is_file() and (recorded is None or file_hash(beside) == recorded):
        return str(beside), None
    if recorded is None and str(name) in bundled_mappings():
        return str(name), None
    return None, (f"live mode drives shapes by AU name: the shot was made with mapping "
                  f"{name!r}, which is not beside the shot{' with the sha256 it recorded' if recorded else ''}; "
                  "give --mapping FILE for live mode on this head")


def _provenance(stage: Usd.Stage, anim: Sdf.Path) -> tuple[dict, dict] | None:
    """(settings, inputs) of what made the character whose animation is ``anim``, from the
    shot layer's customLayerData (one entry a character, by its prim path); None when none
    is that character's."""
    made = dict(stage.GetRootLayer().customLayerData).get("diviseme") or {}
    entries = [dict(v) for k, v in dict(made).items()
               if hasattr(v, "keys") and Sdf.Path.IsValidPathString(str(k))
               and anim.HasPrefix(Sdf.Path(str(k)))]
    if len(entries) != 1:
        return None
    entry = entries[0]
    try:
        settings = json.loads(entry.get("settings") or "{}")
    except (TypeError, ValueError):
        return None
    if not isinstance(settings, dict):
        return None
    return settings, {k: dict(v) for k, v in dict(entry.get("inputs") or {}).items()}


def _joints(stage: Usd.Stage, binding) -> list[str]:
    from pxr import UsdSkel

    skeleton = UsdSkel.Skeleton(stage.GetPrimAtPath(binding.skeleton))
    return [str(j) for j in (skeleton.GetJointsAttr().Get() or [])]
