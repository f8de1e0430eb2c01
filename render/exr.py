"""Frame output through OpenEXR: half RGBA beauty, AOV layers, diviseme header metadata."""

from __future__ import annotations

import os
from fractions import Fraction
from pathlib import Path

import numpy as np
import OpenEXR

from diviseme.atomic import atomic_path
from diviseme.errors import RenderError

COMPRESSION = {"zip": OpenEXR.ZIP_COMPRESSION, "dwaa": OpenEXR.DWAA_COMPRESSION,
               "piz": OpenEXR.PIZ_COMPRESSION, "none": OpenEXR.NO_COMPRESSION}
#: channels every complete frame has (OpenEXR sorts them by name on disk)
REQUIRED = ("R", "G", "B", "A", "depth.Z", "N.X", "N.Y", "N.Z",
            "albedo.R", "albedo.G", "albedo.B")
PREFIX = "diviseme/"
#: the attributes OpenEXR defines (ImfStandardAttributes.h), written under their own names
STANDARD = ("framesPerSecond", "owner", "comments", "chromaticities", "colorInteropID",
            "worldToCamera", "worldToNDC", "software", "capDate", "utcOffset")


def frame_path(folder: str | os.PathLike, shot: str, frame: int) -> Path:
    return Path(folder) / f"{shot}.{frame:04d}.exr"


def _header_value(value):
    if isinstance(value, Fraction):
        return (value.numerator, value.denominator)
    if isinstance(value, bool):
        return int(value)
    if isinstance(value, (int, float, str, tuple, np.ndarray)):
        return value
    return str(value)


def write_frame(target: str | os.PathLike, layers: dict[str, np.ndarray],
                metadata: dict, compression: str = "zip") -> Path:
    """Write one frame atomically. ``layers``: 'RGBA' (H, W, 4), 'depth' (H, W),
    'normal' (H, W, 3, written as N.XYZ), 'albedo' (H, W, 3) and, for a denoised frame,
    optionally 'raw' (H, W, 4): the undenoised beauty; metadata keys go under
    ``diviseme/`` except OpenEXR's standard attributes (exr_header.STANDARD)."""
    rgba = np.ascontiguousarray(layers["RGBA"], dtype=np.float16)
    channels = {"RGBA": rgba, "depth.Z": np.ascontiguousarray(layers["depth"], np.float32)}
    # N is the name compositors (Nuke, Houdini, Blender's passes) look for normals by
    for layer, name, names in (("normal", "N", "XYZ"), ("albedo", "albedo", "RGB"),
                               ("raw", "raw", "RGBA")):
        if layer not in layers:
            continue
        data = layers[layer]
        for i, c in enumerate(names):
            channels[f"{name}.{c}"] = np.ascontiguousarray(data[:, :, i], dtype=np.float16)
    header = {"compression": COMPRESSION[compression], "type": OpenEXR.scanlineimage}
    for key, value in metadata.items():
        name = key if key in STANDARD else PREFIX + key
        header[name] = _header_value(value)
    try:
        with atomic_path(target) as tmp:
            with OpenEXR.File(header, channels) as exr:
                exr.write(str(tmp))
    except RenderError:
        raise
    except Exception as exc:  # OpenEXR raises plain Exceptions; turn them into our kind
        msg = getattr(exc, "message", None) or str(exc)
        raise RenderError(f"cannot write the frame: {msg}", str(target)) from None
    return Path(target)


def read_header(path: str | os.PathLike) -> dict:
    """The header of an EXR, with the ``diviseme/`` prefix taken off our keys."""
    try:
        with OpenEXR.File(str(path), header_only=True) as exr:
            header = dict(exr.header())
    except Exception as exc:  # OpenEXR raises plain RuntimeErrors for unreadable files
        raise RenderError(f"cannot read as an OpenEXR file: {exc}", str(path)) from None
    out = {}
    for key, value in header.items():
        out[key[len(PREFIX):] if key.startswith(PREFIX) else key] = value
    return out


#: scanlines a chunk for each OpenEXR compression code (none, rle, zips, zip, piz, pxr24,
#: b44, b44a, dwaa, dwab), from the OpenEXR file layout
_LINES_PER_CHUNK = {0: 1, 1: 1, 2: 1, 3: 16, 4: 32, 5: 16, 6: 32, 7: 32, 8: 32, 9: 256}


def _chunks_present(path: Path) -> bool:
    """Whether every scanline chunk the offset table lists lies whole inside the file.

    The header alone says nothing about truncation; decoding every pixel to find out costs
    as much as reading the frame. This walks the header and the offset table instead.
    Files that are not single-part scanline images are fully read.
    """
    import struct

    data = path.read_bytes()
    if len(data) < 8 or data[:4] != b"\x76\x2f\x31\x01" or data[5] & 0x1a:  # tiled, deep, multi-part
        return _decodes(path)
    pos, window, compression = 8, None, None
    try:
        while data[pos] != 0:
            name_end = data.index(b"\0", pos)
            type_end = data.index(b"\0", name_end + 1)
            (size,) = struct.unpack_from("<i", data, type_end + 1)
            value = type_end + 5
            name = data[pos:name_end]
            if name == b"dataWindow":
                window = struct.unpack_from("<4i", data, value)
            elif name == b"compression":
                compression = data[value]
            pos = value + size
        pos += 1
        if window is None or compression not in _LINES_PER_CHUNK:
            return _decodes(path)
        lines = window[3] - window[1] + 1
        count = -(-lines // _LINES_PER_CHUNK[compression])
        offsets = struct.unpack_from(f"<{count}Q", data, pos)
        for offset in offsets:
            (packed,) = struct.unpack_from("<i", data, offset + 4)
            if packed < 0 or offset + 8 + packed > len(data):
                return False
    except (IndexError, ValueError, struct.error):
        return False
    return True


def _decodes(path: Path) -> bool:
    try:
        with OpenEXR.File(str(path)) as exr:
            for channel in exr.channels().values():
                channel.pixels  # noqa: B018 - reading is the check
    except Exception:
        return False
    return True


def is_complete(path: str | os.PathLike, expect: dict | None = None,
                legacy: bool = False) -> bool:
    """A frame file that reads whole, has every channel and (optionally) the expected metadata.

    ``legacy``: a frame of an earlier diviseme, whose normals are the layer ``normal``, counts
    as complete too (review reads such frames; a resumed render makes them again)."""
    path = Path(path)
    if not path.is_file():
        return False
    try:
        header = read_header(path)
    except Exception:
        return False
    if not _chunks_present(path):
        return False
    names = {c.name for c in header.get("channels", [])}
    required = set(REQUIRED)
    if legacy and "N.X" not in names:
        required = {c.replace("N.", "normal.") for c in required}
    if not required <= names:
        return False
    return all(header.get(k) == v for k, v in (expect or {}).items())
