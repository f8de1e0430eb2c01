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

from pxr import Usd

from ..errors import DivisemeError

__all__ = ["live_map"]


def live_map(stage: Usd.Stage, shot: Path, character: str | None = None,
             mapping: str | None = None) -> tuple[dict | None, str | None]:
    """``({"targets": {shape: [[au, gain], ...]}, "joints": {motion joint: bone}}, None)``,
    or ``(None, note)`` when the head cannot be bound again (live mode then drives shapes
    of the AUs' own names). ``mapping``: the mapping to use (else the shot's own); one that
    does not bind the head raises its error."""
    from ..database import default_database
    from ..usd.binding import bind_head
    from ..usd.mapping import mappable_names

    explicit = mapping is not None
    if mapping is None:
        mapping, note = _shot_mapping(stage, shot)
        if note:
            return None, note
    names = mappable_names(list(default_database().au_names))
    try:
        binding, shape_map = bind_head(str(shot), names, [], mapping, character, stage=stage)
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


def _shot_mapping(stage: Usd.Stage, shot: Path) -> tuple[str | None, str | None]:
    """The mapping the shot was made with (None: none was), found again: a bundled name, or
    the file of its name beside the shot with the sha256 the provenance holds; else a note.
    A shot names its inputs by file name only, so a studio mapping elsewhere needs --mapping."""
    from ..usd.mapping import bundled_mappings
    from ..usd.placement import file_hash

    found = _provenance(stage)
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


def _provenance(stage: Usd.Stage) -> tuple[dict, dict] | None:
    """(settings, inputs) of the shot's provenance in its layers' customLayerData."""
    for layer in stage.GetLayerStack():
        data = dict(layer.customLayerData).get("diviseme")
        if not data:
            continue
        data = dict(data)
        entries = [data] if "settings" in data else [dict(v) for v in data.values()
                                                      if hasattr(v, "keys")]
        for entry in entries:
            try:
                settings = json.loads(entry.get("settings") or "{}")
            except (TypeError, ValueError):
                continue
            if isinstance(settings, dict):
                inputs = {k: dict(v) for k, v in dict(entry.get("inputs") or {}).items()}
                return settings, inputs
    return None


def _joints(stage: Usd.Stage, binding) -> list[str]:
    from pxr import UsdSkel

    skeleton = UsdSkel.Skeleton(stage.GetPrimAtPath(binding.skeleton))
    return [str(j) for j in (skeleton.GetJointsAttr().Get() or [])]
