"""Baking a mapping into a head: each AU becomes a BlendShape of its own on every mesh it moves.

A head driven through a mapping (ARKit's 52 shapes, say) is turned into one that the
generator drives by name: for every mesh and every AU of the database and the living
head, the new BlendShape's offsets are the mapping's gain-weighted sum of that mesh's
shapes (their first sub-shape; inbetweens are not baked), kept where a point moves. The
new shapes carry DivisemeActionUnitAPI and are appended to the mesh's skel:blendShapes
and skel:blendShapeTargets. The SkelRoot keeps the mapping's name and head-motion joint
names (usd.baked_mapping); the skeleton, its bind transforms and the materials are the
head's own, untouched. The result is a layer over the head (the asset untouched), or
with ``flatten`` one self-contained asset.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import StageError
from ..usd.baked_mapping import record_baked

#: Offsets at or below this (stage units) are left out of a baked shape.
KEEP_OFFSET = 1e-6

__all__ = ["bake_layer"]


def _offsets(stage, target, count: int) -> np.ndarray:
    """Dense offsets of a BlendShape prim over a mesh of ``count`` points."""
    from pxr import UsdSkel

    shape = UsdSkel.BlendShape(stage.GetPrimAtPath(target))
    offsets = np.asarray(shape.GetOffsetsAttr().Get() or [], dtype=np.float64)
    dense = np.zeros((count, 3))
    indices = shape.GetPointIndicesAttr().Get()
    if indices is not None and len(indices):
        dense[np.asarray(indices, dtype=np.int64)] = offsets
    elif len(offsets) == count:
        dense = offsets
    return dense


def _groups():
    from ..database import default_database
    from ..motion.emotion import default_emotion_set

    units = {u.name: (u.index, u.description, u.group) for u in default_database().action_units}
    for name, (group, _) in default_emotion_set().shapes.items():
        units.setdefault(name, (0, f"the living head's {name}", group))
    return units


def bake_layer(head: Path, binding, shape_map, layer=None):
    """An anonymous layer over ``head`` holding every AU as a BlendShape of each mesh
    (``layer``: one made by overlay_layer already, holding shapes added before the bake)."""
    from pxr import Usd, UsdGeom, UsdSkel, Vt

    from ..usd.overlay import overlay_layer
    from ..usd.schema import apply_action_unit

    layer = layer if layer is not None else overlay_layer(head, "baked.usda")
    stage = Usd.Stage.Open(layer)
    stage.SetEditTarget(layer)
    units = _groups()
    column = {t: i for i, t in enumerate(shape_map.shape_names)}
    baked = 0
    for mesh in binding.mesh_shapes:
        prim = stage.GetPrimAtPath(mesh.mesh)
        count = len(UsdGeom.PointBased(prim).GetPointsAttr().Get() or [])
        rel = UsdSkel.BindingAPI(prim).GetBlendShapeTargetsRel()
        targets = dict(zip(mesh.tokens, rel.GetTargets()))
        clash = [au for au in shape_map.au_names if au in mesh.tokens]
        if clash:
            raise StageError(f"the mesh already has shapes named {', '.join(clash[:4])}; it "
                             "needs no baking for them (drive it by name)", str(mesh.mesh))
        tokens, paths = list(mesh.tokens), list(rel.GetTargets())
        for row, au in enumerate(shape_map.au_names):
            pairs = [(t, shape_map.gains[row, column[t]]) for t in mesh.tokens
                     if t in column and shape_map.gains[row, column[t]] > 0]
            if not pairs:
                continue
            total = sum(g * _offsets(stage, targets[t], count) for t, g in pairs)
            keep = np.flatnonzero(np.abs(total).max(axis=1) > KEEP_OFFSET)
            if not len(keep):
                continue
            shape = UsdSkel.BlendShape.Define(stage, mesh.mesh.AppendChild(au))
            shape.CreateOffsetsAttr(Vt.Vec3fArray.FromNumpy(total[keep].astype(np.float32)))
            shape.CreatePointIndicesAttr(Vt.IntArray.FromNumpy(keep.astype(np.int32)))
            index, description, group = units.get(au, (0, "", "mouth"))
            apply_action_unit(shape.GetPrim(), index, au, description, group)
            tokens.append(au)
            paths.append(shape.GetPath())
            baked += 1
        if len(tokens) > len(mesh.tokens):
            api = UsdSkel.BindingAPI(prim)
            api.CreateBlendShapesAttr().Set(Vt.TokenArray(tokens))
            api.CreateBlendShapeTargetsRel().SetTargets(paths)
    if not baked:
        raise StageError("the mapping moves no mesh of the head: nothing to bake",
                         str(binding.skel_root))
    mapping = shape_map.mapping
    if mapping is not None:  # the shots of the baked head still find Neck, mixamorig:Head ...
        record_baked(stage.GetPrimAtPath(binding.skel_root), mapping.name, mapping.joints)
    return layer
