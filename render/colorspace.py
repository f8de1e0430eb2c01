"""The colour space of a frame's pixels (``colorspaces.json``): convert, and tag the EXR."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from pathlib import Path

import numpy as np

from diviseme.datafiles import load_json
from diviseme.errors import DatabaseError, InputError

SPACES_PATH = Path(__file__).resolve().parent / "colorspaces.json"
SCHEMA = "diviseme.ColorSpaces"


@dataclass(frozen=True)
class ColorSpace:
    name: str
    description: str
    ocio: str
    interop_id: str
    chromaticities: tuple[float, ...]  # red x y, green x y, blue x y, white x y
    from_lin_rec709: np.ndarray  # 3x3, column vectors: out = M @ rgb

    def convert(self, rgb: np.ndarray) -> np.ndarray:
        """Linear Rec.709 pixels (..., 3) in this space (float32)."""
        if np.array_equal(self.from_lin_rec709, np.eye(3)):
            return np.asarray(rgb, np.float32)
        return (np.asarray(rgb, np.float64) @ self.from_lin_rec709.T).astype(np.float32)


@cache
def spaces(path: str | Path = SPACES_PATH) -> dict[str, ColorSpace]:
    """Every colour space of the data file, by name, checked."""
    data = load_json(path, SCHEMA)
    table = data.get("spaces")
    if not isinstance(table, dict) or not table:
        raise DatabaseError("'spaces' must be an object of named colour spaces", str(path))
    out = {}
    for name, entry in table.items():
        where = f"{path}: spaces.{name}"
        chroma = entry.get("chromaticities")
        matrix = np.array(entry.get("from_lin_rec709"), dtype=np.float64)
        if not (isinstance(chroma, list) and len(chroma) == 8
                and all(isinstance(v, (int, float)) and 0 <= v <= 1 for v in chroma)):
            raise DatabaseError("chromaticities must be 8 numbers in [0, 1] (red, green, blue "
                                "and white x y)", where)
        if matrix.shape != (3, 3) or not np.isfinite(matrix).all():
            raise DatabaseError("from_lin_rec709 must be a 3x3 matrix of numbers", where)
        # white in, white out: a matrix that tints neutrals is a typing error in the file
        if not np.allclose(matrix.sum(axis=1), 1.0, atol=1e-4):
            raise DatabaseError("from_lin_rec709 must keep white white (each row sums to 1)",
                                where)
        for key in ("ocio", "interop_id"):
            if not isinstance(entry.get(key), str) or not entry[key]:
                raise DatabaseError(f"{key} must be a name", where)
        out[name] = ColorSpace(name, str(entry.get("description", "")), entry["ocio"],
                               entry["interop_id"], tuple(float(v) for v in chroma), matrix)
    default = data.get("default")
    if default not in out:
        raise DatabaseError(f"default {default!r} is not one of the spaces", str(path))
    return out


def resolve(name: str | None) -> ColorSpace:
    """The colour space called ``name`` (None: the default), or an InputError naming them."""
    known = spaces()
    name = name or load_json(SPACES_PATH, SCHEMA)["default"]
    if name not in known:
        raise InputError(f"unknown colour space {name!r}; choose one of {', '.join(known)}")
    return known[name]


def of_header(header: dict) -> ColorSpace:
    """The colour space an EXR header declares (colorInteropID, else chromaticities); frames
    that declare none are linear Rec.709, as every frame before these tags was."""
    known = spaces().values()
    interop = header.get("colorInteropID")
    for space in known:
        if interop == space.interop_id:
            return space
    chroma = header.get("chromaticities")
    if chroma is not None:
        for space in known:
            if np.allclose(chroma, space.chromaticities, atol=1e-3):
                return space
    return resolve(None)
