"""ARKit-52 curves in the CSV layout Epic's Live Link Face app records.

``Timecode,BlendShapeCount,EyeBlinkLeft,...,TongueOut,HeadYaw,...,RightEyeRoll``: the
columns of data/exports/arkit_csv.json, the mouth through the bundled ``arkit`` mapping
(each AU a weighted sum of ARKit shapes, with its reasons), timecode from the frame
number at the shot's rate (non-drop-frame at the nominal rate for 23.976 and 29.97).
"""

from __future__ import annotations

import csv
import io

from ..datafiles import bundled
from ..errors import InputError

NAME = "arkit-csv"


def timecode(frame: int, fps) -> str:
    """``HH:MM:SS:FF.mmm`` of a frame number, as Live Link Face writes it."""
    nominal = max(1, round(float(fps)))
    ff = frame % nominal
    seconds = frame // nominal
    return f"{seconds // 3600:02d}:{seconds // 60 % 60:02d}:{seconds % 60:02d}:{ff:02d}.000"


def curves(tracks):
    """(column names, frames x columns weights) of the 52 ARKit shapes."""
    from ..usd.mapping import ShapeMap, load_mapping

    layout = bundled("exports/arkit_csv.json", "diviseme.ArkitCsv")
    names = list(tracks.au_names)
    mapping = load_mapping(layout["mapping"], names)
    shapes = ShapeMap.from_mapping(mapping, names, f"mapping {mapping.name}")
    weights = shapes.apply(tracks.weights)
    index = {s[0].upper() + s[1:]: i for i, s in enumerate(shapes.shape_names)}
    unknown = sorted(set(index) - set(layout["columns"]))
    if unknown:
        raise InputError(f"the {layout['mapping']} mapping names shapes Live Link Face does not "
                         f"have: {', '.join(unknown)}")
    return layout, [(c, index.get(c)) for c in layout["columns"]], weights


def to_text(tracks) -> str:
    layout, columns, weights = curves(tracks)
    extra = layout["extra_columns"]
    buf = io.StringIO()
    out = csv.writer(buf, lineterminator="\n")
    out.writerow(["Timecode", "BlendShapeCount", *(c for c, _ in columns), *extra])
    count = len(columns) + len(extra)
    for row, frame in enumerate(tracks.frames):
        values = [f"{weights[row, i]:.6f}" if i is not None else "0" for _, i in columns]
        out.writerow([timecode(int(frame), tracks.fps), count, *values, *("0" * len(extra))])
    return buf.getvalue()
