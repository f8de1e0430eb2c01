"""The ICT-FaceKit heads of ../shared/data/heads/ict-facekit: paths, hand-picked landmarks."""

from __future__ import annotations

from pathlib import Path

import pytest
from pxr import Sdf, Usd

import diviseme  # noqa: F401  (registers the schema)
from diviseme.usd import schema

ICT = Path("heads") / "ict-facekit"
PARTS = ICT / "ict-arkit-parts.usdc"
SINGLE = ICT / "ict-arkit.usdc"
PARTS_FACE = "/root/Armature/Face/Face"
PARTS_TEETH = "/root/Armature/Teeth/Teeth"
PARTS_TONGUE = "/root/Armature/GumsTongue/GumsTongue"
SINGLE_FACE = "/root/ICTFaceModel/ICTFaceModel"

# Picked by hand on the neutral face (ICT vertex = Face point index, world cm, Y up):
# the inner lip contour where the lips meet on the midline (the upper lip's lowest front
# vertex, the lower lip's highest), the commissures where the lip seam ends, the
# gnathion (the chin's most forward-down midline point) and the pronasale.
HAND_LANDMARKS = {
    "upperLipCenter": 5533,   # (0, -3.324, 11.281)
    "lowerLipCenter": 5517,   # (0, -3.400, 11.253)
    "mouthCornerLeft": 6102,  # (+2.284, -3.501, 10.215), the subject's left
    "mouthCornerRight": 5597,  # (-2.284, -3.501, 10.215)
    "chin": 966,              # (0, -7.567, 10.432)
    "noseTip": 4841,          # (0, 0.091, 13.088)
}

# the edge of the upper left central incisor next to the midline (Teeth point = ICT - 17039)
HAND_INCISOR = {"mesh": PARTS_TEETH, "point": 1036}  # (0.054, -3.519, 10.632)
TEETH_OFFSET = 17039


def ict_path(shared_data: Path, which: Path) -> Path:
    path = shared_data / which
    if not path.is_file():
        pytest.skip(f"ICT-FaceKit head not found at {path}")
    return path


def marked_head(source: Path, target: Path, face: str = PARTS_FACE,
                landmarks: dict[str, int] | None = None, incisor: bool = False) -> Path:
    """A layer over ``source`` (the asset untouched) that puts landmarks on its face mesh,
    and with ``incisor`` upperIncisorEdge on the teeth (on the face of the one-mesh head)."""
    layer = Sdf.Layer.CreateNew(str(target))
    layer.subLayerPaths.append(str(source))
    asset = Sdf.Layer.FindOrOpen(str(source))
    for key in ("upAxis", "metersPerUnit", "defaultPrim"):  # stage metadata: root layer only
        if asset.pseudoRoot.HasInfo(key):
            layer.pseudoRoot.SetInfo(key, asset.pseudoRoot.GetInfo(key))
    stage = Usd.Stage.Open(layer)
    stage.SetEditTarget(layer)
    marks = landmarks or HAND_LANDMARKS
    marks = dict(marks)
    if incisor and face != PARTS_FACE:
        marks["upperIncisorEdge"] = HAND_INCISOR["point"] + TEETH_OFFSET
    schema.apply_landmarks(stage.GetPrimAtPath(face), list(marks), list(marks.values()))
    if incisor and face == PARTS_FACE:
        schema.apply_landmarks(stage.GetPrimAtPath(HAND_INCISOR["mesh"]), ["upperIncisorEdge"],
                               [HAND_INCISOR["point"]])
    layer.Save()
    return target
