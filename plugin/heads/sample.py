"""Builds the sample talking head: a UsdSkel asset whose action units are blendshapes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pxr import Usd

from ..database import default_database
from ..datafiles import bundled
from ..errors import DatabaseError
from .asset import ShapeInfo, Skinning, define_head, export_stage
from .parts import build_parts
from .shapes import jaw_weights, shape_offsets

__all__ = [
    "EYE_TEXTURE",
    "TEXTURE",
    "build_head_stage",
    "head_shapes",
    "load_head_params",
    "write_head",
]

TEXTURE = "textures/skin.png"
EYE_TEXTURE = "textures/eye.png"
# (linear diffuseColor, roughness, texture, metallic, ior): skin and eyes are dielectrics
# that reflect a few percent head-on; the mouth cavity next to nothing, so it stays dark
LOOKS = {
    "Skin": ((0.6, 0.33, 0.22), 0.5, f"./{TEXTURE}", 0.0, 1.4),
    "Teeth": ((0.74, 0.7, 0.6), 0.3, None, 0.0, 1.55),
    "Tongue": ((0.66, 0.24, 0.26), 0.4, None, 0.0, 1.4),
    "MouthCavity": ((0.02, 0.004, 0.004), 1.0, None, 0.0, 1.05),
    "Eye": ((0.66, 0.63, 0.58), 0.22, f"./{EYE_TEXTURE}", 0.0, 1.376),
    "Sclera": ((0.66, 0.63, 0.58), 0.22, None, 0.0, 1.376),
    "Iris": ((0.12, 0.2, 0.26), 0.22, None, 0.0, 1.376),
    "Pupil": ((0.005, 0.005, 0.005), 0.22, None, 0.0, 1.376),
}
PART_LOOKS = {
    "Face": "Skin",
    "UpperTeeth": "Teeth",
    "LowerTeeth": "Teeth",
    "Tongue": "Tongue",
    "MouthCavity": "MouthCavity",
    # the whole eyeball too, for renderers that ignore GeomSubset bindings
    "EyeLeft": "Eye",
    "EyeRight": "Eye",
}
EYE_SUBSETS = {"sclera": "Sclera", "iris": "Iris", "pupil": "Pupil"}
ROOT, NECK, HEAD, JAW = range(4)


def load_head_params() -> dict:
    """The bundled head parameters, checked against the database's AU names."""
    params = bundled("head.json", "diviseme.HeadParameters")
    names = [s.get("name") for s in params.get("shapes", [])]
    missing = [n for n in default_database().au_names if n not in names]
    if missing:
        raise DatabaseError(f"head.json defines no shape for AUs {missing}", "head.json")
    return params


def head_shapes(parts, params: dict) -> list[ShapeInfo]:
    """Every blendshape of the head: the database's AUs first, then eyes, brows, emotion."""
    db = {au.name: au for au in default_database().action_units}
    out = []
    extra_index = max(au.index for au in db.values()) + 1
    for spec in params["shapes"]:
        name = spec["name"]
        if name in db:
            index, desc, group = db[name].index, db[name].description, db[name].group
        else:
            index, desc, group = (
                extra_index,
                spec.get("description", ""),
                spec.get("group", "emotion"),
            )
            extra_index += 1
        out.append(
            ShapeInfo(name, index, desc, group, shape_offsets(parts, spec["controls"], params))
        )
    return out


def _skins(parts, params: dict) -> dict[str, Skinning]:
    face = parts["Face"]
    w = jaw_weights(face, params)
    # the neck joint holds the throat; the head joint the rest; the jaw its share
    neck = np.clip((12.0 - face.points[:, 1]) / 6.0, 0.0, 1.0) * (w < 1e-3)
    first = np.where(w > 1e-3, JAW, np.where(neck > 0, NECK, HEAD))
    wfirst = np.where(w > 1e-3, w, np.where(neck > 0, neck, 1.0))
    second = np.full(len(w), HEAD)
    skins = {"Face": Skinning(np.stack([first, second], 1), np.stack([wfirst, 1.0 - wfirst], 1))}
    rigid = lambda j: Skinning(np.array([j]), np.array([1.0]), rigid=True)  # noqa: E731
    skins["UpperTeeth"] = rigid(HEAD)
    skins["LowerTeeth"] = rigid(JAW)
    skins["Tongue"] = rigid(JAW)
    skins["EyeLeft"] = rigid(HEAD)
    skins["EyeRight"] = rigid(HEAD)
    cav = parts["MouthCavity"].points[:, 1]
    wc = np.clip((cav.mean() + 0.6 - cav) / 1.4, 0.0, 1.0)
    skins["MouthCavity"] = Skinning(
        np.stack([np.full(len(cav), JAW), np.full(len(cav), HEAD)], 1), np.stack([wc, 1.0 - wc], 1)
    )
    return skins


def build_head_stage(params: dict | None = None) -> tuple[Usd.Stage, dict]:
    """The sample head on an in-memory stage, plus its parts (for the texture and tests)."""
    params = params or load_head_params()
    parts = build_parts(params)
    shapes = head_shapes(parts, params)
    stage = Usd.Stage.CreateInMemory()
    joints = {k: np.asarray(v, float) for k, v in params["skeleton"].items()}
    define_head(
        stage,
        parts,
        _skins(parts, params),
        shapes,
        joints,
        LOOKS,
        {"EyeLeft": EYE_SUBSETS, "EyeRight": EYE_SUBSETS},
    )
    from pxr import UsdShade

    for name, look in PART_LOOKS.items():
        UsdShade.MaterialBindingAPI.Apply(stage.GetPrimAtPath(f"/Head/Geom/{name}")).Bind(
            UsdShade.Material(stage.GetPrimAtPath(f"/Head/Looks/{look}"))
        )
    stage.GetRootLayer().documentation = (
        "diviseme sample head: built by `diviseme head` from plugin/data/head.json"
    )
    return stage, parts


def write_head(path: str | Path, texture: bool = True) -> dict:
    """Write the sample head (and its texture beside it); returns figures for the report."""
    from .texture import eye_texture, skin_texture, write_texture

    path = Path(path)
    params = load_head_params()
    stage, parts = build_head_stage(params)
    if texture:
        write_texture(skin_texture(parts["Face"], params), path.parent / TEXTURE)
        write_texture(eye_texture(params["eyes"]), path.parent / EYE_TEXTURE)
    export_stage(stage, path)
    return {
        "points": {n: len(p.points) for n, p in parts.items()},
        "faces": {n: len(p.counts) for n, p in parts.items()},
        "shapes": len(params["shapes"]),
    }
