"""Meta/Oculus Lipsync's 15 viseme weights a frame, as CSV: ``frame,time,sil,PP,...,ou``.

Oculus Lipsync reports a weight per viseme per frame; diviseme gives the viseme of the
phoneme sounding at each frame weight 1 (data/exports/oculus.json says which and why).
"""

from __future__ import annotations

import csv
import io

from .viseme_runs import viseme_at_frames, viseme_table

NAME = "oculus-visemes"


def to_text(tracks) -> str:
    visemes, table = viseme_table("oculus")
    buf = io.StringIO()
    out = csv.writer(buf, lineterminator="\n")
    out.writerow(["frame", "time", *visemes])
    for frame, t, shape in zip(tracks.frames, tracks.times, viseme_at_frames(tracks, table)):
        out.writerow([int(frame), f"{float(t):.6f}", *("1" if v == shape else "0" for v in visemes)])
    return buf.getvalue()
