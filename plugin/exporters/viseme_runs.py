"""Phonemes to another tool's visemes: the mapping data files, and timed runs of one viseme."""

from __future__ import annotations

from functools import cache

from ..datafiles import bundled
from ..errors import InputError

SCHEMA = "diviseme.VisemeExport"

__all__ = ["viseme_table", "viseme_of", "runs", "viseme_at_frames"]


@cache
def viseme_table(name: str) -> tuple[tuple[str, ...], dict[str, str]]:
    """(the tool's visemes in order, SAMPA phoneme -> viseme) from data/exports/<name>.json.

    Checked on load: every phoneme's viseme is one the tool has, and every phoneme of
    diviseme's inventory is mapped.
    """
    from ..phonemes import default_phoneme_set

    where = f"data/exports/{name}.json"
    data = bundled(f"exports/{name}.json", SCHEMA)
    visemes = tuple(data["visemes"])
    table = {}
    for phone, entry in data["phonemes"].items():
        if entry.get("viseme") not in visemes or not entry.get("reason"):
            raise InputError(f"phoneme {phone!r} needs a viseme of {', '.join(visemes)} and a "
                             "reason", where)
        table[phone] = entry["viseme"]
    missing = [p for p in default_phoneme_set().symbols if p not in table]
    if missing:
        raise InputError(f"no viseme for phoneme(s) {', '.join(missing)}", where)
    return visemes, table


def viseme_of(symbol: str, table: dict[str, str]) -> str:
    return table.get(symbol, table["_"])


def runs(tracks, table: dict[str, str]) -> list[tuple[float, float, str]]:
    """(start, end, viseme) in seconds over the utterance, neighbours of one viseme merged."""
    out: list[list] = []
    for phone in tracks.utterance.phones if tracks.utterance is not None else ():
        shape = viseme_of(phone.symbol, table)
        if out and out[-1][2] == shape and abs(out[-1][1] - phone.start) < 1e-9:
            out[-1][1] = phone.end
        else:
            out.append([phone.start, phone.end, shape])
    return [(float(a), float(b), s) for a, b, s in out]


def viseme_at_frames(tracks, table: dict[str, str]) -> list[str]:
    """The viseme sounding at each frame's time (the rest viseme outside the speech)."""
    import bisect

    phones = tracks.utterance.phones if tracks.utterance is not None else ()
    starts = [p.start for p in phones]
    out = []
    for t in tracks.times:
        i = bisect.bisect_right(starts, float(t) + 1e-9) - 1
        inside = 0 <= i < len(phones) and float(t) < phones[i].end - 1e-9
        out.append(viseme_of(phones[i].symbol, table) if inside else table["_"])
    return out
