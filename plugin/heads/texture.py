"""The sample head's procedural skin texture (tone, lips, brows), written with OpenImageIO."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..atomic import atomic_path
from ..datafiles import bundled
from ..errors import StageError
from .geometry import MeshData, vermilion

__all__ = ["eye_texture", "skin_texture", "write_texture"]

#: linear albedo of each painted region, from the head parameters (plugin/data/head.json)
_COLOURS = {name: np.array(rgb) for name, rgb in
            bundled("head.json", "diviseme.HeadParameters")["texture_colours"].items()}
SKIN = _COLOURS["skin"]
LIP = _COLOURS["lip"]
INNER = _COLOURS["inner"]
BROW = _COLOURS["brow"]
BLUSH = _COLOURS["blush"]
STUBBLE = _COLOURS["stubble"]
SCLERA = _COLOURS["sclera"]
VEINED = _COLOURS["veined"]
IRIS_IN = _COLOURS["iris_in"]
IRIS_OUT = _COLOURS["iris_out"]
LIMBUS = _COLOURS["limbus"]
PUPIL = _COLOURS["pupil"]


def _noise(size: int, cells: int, rng: np.random.Generator) -> np.ndarray:
    """Smooth value noise in [-1, 1]: a random lattice upsampled bilinearly."""
    lattice = rng.uniform(-1.0, 1.0, (cells + 1, cells + 1))
    x = np.linspace(0, cells, size, endpoint=False)
    i = np.floor(x).astype(int)
    f = x - i
    f = f * f * (3 - 2 * f)
    a = lattice[i][:, i] * (1 - f)[None, :] + lattice[i][:, i + 1] * f[None, :]
    b = lattice[i + 1][:, i] * (1 - f)[None, :] + lattice[i + 1][:, i + 1] * f[None, :]
    return a * (1 - f)[:, None] + b * f[:, None]


def _step(e0: float, e1: float, x: np.ndarray) -> np.ndarray:
    t = np.clip((x - e0) / (e1 - e0), 0.0, 1.0)
    return t * t * (3 - 2 * t)


def _mix(img: np.ndarray, colour, amount: np.ndarray) -> np.ndarray:
    return img + (np.asarray(colour) - img) * np.clip(amount, 0.0, 1.0)[..., None]


def _surface_points(face: MeshData, size: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rest position under every texel, and the texel's grid angles (u, v)."""
    fr = face.tags["frame"]
    rows, cols = fr["rows"], fr["cols"]
    nr, nc = len(rows), len(cols)
    t = 1.0 - (np.arange(size) + 0.5) / size
    s = (np.arange(size) + 0.5) / size
    fi = np.clip((t - 0.02) / 0.93 * (nr - 1), 0, nr - 1)
    fj = s * (nc - 1)
    grid = face.points[: nr * nc].reshape(nr, nc, 3)
    i0 = np.minimum(np.floor(fi).astype(int), nr - 2)
    j0 = np.minimum(np.floor(fj).astype(int), nc - 2)
    ti, tj = (fi - i0)[:, None, None], (fj - j0)[None, :, None]
    p = (grid[i0][:, j0] * (1 - tj) + grid[i0][:, j0 + 1] * tj) * (1 - ti) + (
        grid[i0 + 1][:, j0] * (1 - tj) + grid[i0 + 1][:, j0 + 1] * tj
    ) * ti
    u = np.interp(fj, np.arange(nc), cols)[None, :]
    v = np.interp(fi, np.arange(nr), rows)[:, None]
    return p, u, v


def skin_texture(face: MeshData, params: dict, size: int = 512) -> np.ndarray:
    """(size, size, 3) float RGB in [0, 1]; row 0 is the top of the image (t = 1).

    Only broad variation: at review resolutions fine noise reads as sandpaper, so tone
    changes over centimetres (redness of cheeks, nose, ears and lips, darker brows, a
    faint shaved beard area), never texel to texel.
    """
    fr = face.tags["frame"]
    rows, cols = fr["rows"], fr["cols"]
    p, u, v = _surface_points(face, size)
    grid = face.points[: len(rows) * len(cols)].reshape(len(rows), len(cols), 3)
    u_c = cols[fr["col_mid"] + fr["corner"]]
    r_m = float(np.linalg.norm(grid[fr["row_m"], fr["col_mid"]] - fr["centre"]))
    lip = vermilion(u / u_c, (v - rows[fr["row_m"]]) * r_m, params["mouth"])

    rng = np.random.default_rng(20240611)
    tone = 0.03 * _noise(size, 5, rng) + 0.012 * _noise(size, 12, rng)
    img = SKIN * (1.0 + tone[..., None])
    x, y, z = p[..., 0], p[..., 1], p[..., 2]
    ax = np.abs(x)
    front = _step(3.0, 6.0, z)
    # shaved beard: upper lip, chin and jaw, fading up the cheeks and down the neck
    beard = _step(15.8, 14.2, y) * _step(7.5, 10.0, y) * _step(-2.0, 3.0, z)
    beard *= 1.0 - 0.6 * _step(1.6, 0.4, ax) * _step(14.6, 15.6, y)  # not under the nostrils
    img = _mix(img, STUBBLE, 0.22 * beard)
    blush = sum(np.exp(-(((x - 3.7 * sx) / 2.0) ** 2 + ((y - 17.2) / 1.8) ** 2)) for sx in (1, -1))
    img = _mix(img, BLUSH, 0.42 * blush * front)
    nose = np.exp(-((x / 1.3) ** 2 + ((y - 16.9) / 1.4) ** 2)) * _step(9.0, 11.0, z)
    img = _mix(img, BLUSH, 0.45 * nose)
    ears = np.exp(-(((ax - 7.2) / 1.2) ** 2 + ((y - 19.6) / 2.6) ** 2))
    img = _mix(img, BLUSH, 0.35 * ears)
    # brows: thick at the inner end, arched, tapering to the tail; soft edges only
    along = (ax - 1.0) / 4.3
    arc = 22.75 + 0.45 * np.sin(np.pi * np.clip(along, 0, 1) * 0.8) - 0.25 * along
    half = 0.5 - 0.28 * np.clip(along, 0, 1)
    band = _step(1.0, 0.45, np.abs(y - arc) / half)
    ends = _step(-0.06, 0.06, along) * _step(1.05, 0.8, along)
    img = _mix(img, BROW, 0.85 * band * ends * front)
    lids = sum(np.exp(-(((x - 3.2 * sx) / 1.6) ** 2 + ((y - 21.1) / 1.0) ** 2)) for sx in (1, -1))
    img = img * (1.0 - 0.08 * lids * front)[..., None]  # a little darker round the eyes
    img = _mix(img, LIP, lip)
    t = 1.0 - (np.arange(size) + 0.5) / size
    img[t > 0.955] = INNER
    return np.clip(img, 0.0, 1.0)


def eye_texture(eyes: dict, size: int = 256) -> np.ndarray:
    """(size, 16, 3) RGB: the eyeball's colour against its polar angle (``st`` t = angle / 180).

    Row 0 (t = 1) is the back of the eye; the pupil is at the bottom row.
    """
    polar = (1.0 - (np.arange(size) + 0.5) / size) * 180.0
    pupil, iris = eyes["pupil_deg"], eyes["iris_deg"]
    r = np.clip((polar - pupil) / (iris - pupil), 0.0, 1.0)
    col = IRIS_IN + (IRIS_OUT - IRIS_IN) * r[:, None] ** 0.7
    col = col + (LIMBUS - col) * _step(0.7, 1.0, r)[:, None]
    sclera = SCLERA + (VEINED - SCLERA) * _step(60.0, 110.0, polar)[:, None]
    col = np.where((polar < iris)[:, None], col, sclera)
    col = col + (PUPIL - col) * _step(pupil + 0.6, pupil - 0.6, polar)[:, None]
    # the limbus blends a degree into the sclera rather than cutting it
    edge = _step(iris + 1.5, iris, polar) * (polar >= iris)
    col = col + (LIMBUS - col) * (0.6 * edge)[:, None]
    return np.repeat(col[:, None, :], 16, axis=1)


def write_texture(image: np.ndarray, path: str | Path) -> None:
    """Write an RGB float image as 8-bit PNG through OpenImageIO, atomically."""
    import OpenImageIO as oiio

    path = Path(path)
    data = np.round(image * 255.0).astype(np.uint8)
    spec = oiio.ImageSpec(data.shape[1], data.shape[0], 3, oiio.UINT8)
    with atomic_path(path) as tmp:
        out = oiio.ImageOutput.create(str(tmp))
        if out is None or not out.open(str(tmp), spec):
            raise StageError(f"cannot write texture: {oiio.geterror()}", str(path))
        out.write_image(data)
        out.close()
