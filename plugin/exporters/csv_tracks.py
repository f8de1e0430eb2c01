"""AU weight tracks as CSV: a header ``frame,time,<AU names>``, then one row a frame."""

from __future__ import annotations

import io

NAME = "csv"


def to_text(tracks) -> str:
    """The tracks as CSV text, weights and times to six decimals."""
    buf = io.StringIO()
    buf.write("frame,time," + ",".join(tracks.au_names) + "\n")
    frames = tracks.frames
    for i in range(len(tracks.times)):
        row = ",".join(f"{w:.6f}" for w in tracks.weights[i])
        buf.write(f"{frames[i]},{tracks.times[i]:.6f},{row}\n")
    return buf.getvalue()
