"""AU weight tracks as CSV: a header ``frame,time,<AU names>``, then one row a frame."""

from __future__ import annotations

import csv
import io

NAME = "csv"


def to_text(tracks) -> str:
    """The tracks as CSV text, weights and times to six decimals."""
    buf = io.StringIO()
    out = csv.writer(buf, lineterminator="\n")
    out.writerow(["frame", "time", *tracks.au_names])
    frames = tracks.frames
    for i in range(len(tracks.times)):
        out.writerow([frames[i], f"{tracks.times[i]:.6f}",
                      *(f"{w:.6f}" for w in tracks.weights[i])])
    return buf.getvalue()
