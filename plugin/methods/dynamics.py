"""How real lips move between the di-viseme landmarks (data/dynamics.json).

Three rules over the paper's method, each data with its reason, all off with
``dynamics=False`` (``--no-dynamics``), which gives the paper's linear cross-fade exactly:

- rounding is anticipated: a consonant shortly before a rounded vowel of its phrase drops
  its transition out of the unrounded vowel before it (methods/diviseme.py);
- a contact's plateau never covers the frame of the vowel beside it (contacts.py);
- every AU weight is the cross-fade averaged over a raised-cosine window in seconds
  (``smoothed_weights``): bounded speed, continuous acceleration, the same at every frame
  rate. Contacts are kept exactly: frames inside a plateau keep their unsmoothed weights
  and a contact AU never falls below its unsmoothed weight.

A smoothed frame reads the cross-fade at most ``reach`` seconds either side of it, which is
all a stream has to wait for beyond the landmarks themselves.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..datafiles import bundled
from ..errors import DatabaseError
from ..tracks import interpolate

SCHEMA = "diviseme.Dynamics"
_KEYS = ("rounded_groups", "rounding_anticipation_s", "smoothing_s", "smoothing_taps",
         "ease_s", "vowel_clear_of_contacts")

__all__ = ["Dynamics", "default_dynamics", "held_mask", "lookahead", "smoothed_weights"]


@dataclass(frozen=True)
class Dynamics:
    rounded_groups: tuple[str, ...] = ("Both",)
    rounding_anticipation_s: float = 0.25
    smoothing_s: float = 0.12
    smoothing_taps: int = 9
    ease_s: float = 0.1
    vowel_clear_of_contacts: bool = True

    @classmethod
    def from_dict(cls, data: dict, where: str = "dynamics.json") -> Dynamics:
        from ..visemes import VOWEL_GROUPS

        missing = [k for k in _KEYS if k not in data]
        if missing:
            raise DatabaseError(f"dynamics parameters missing: {', '.join(missing)}", where)
        groups, taps = data["rounded_groups"], data["smoothing_taps"]
        if not isinstance(groups, list) or any(g not in VOWEL_GROUPS for g in groups):
            raise DatabaseError(f"rounded_groups must list vowel groups ({', '.join(VOWEL_GROUPS)})",
                                where)
        if isinstance(taps, bool) or not isinstance(taps, int) or not 1 <= taps <= 99 or taps % 2 == 0:
            raise DatabaseError(f"smoothing_taps is {taps!r}; use an odd whole number from 1 to 99",
                                where)
        for name in ("rounding_anticipation_s", "smoothing_s", "ease_s"):
            value = data[name]
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 <= value <= 1:
                raise DatabaseError(f"{name} is {value!r}; use seconds from 0 to 1", where)
        if not isinstance(data["vowel_clear_of_contacts"], bool):
            raise DatabaseError("vowel_clear_of_contacts must be true or false", where)
        return cls(tuple(groups), float(data["rounding_anticipation_s"]),
                   float(data["smoothing_s"]), int(taps), float(data["ease_s"]),
                   data["vowel_clear_of_contacts"])

    @property
    def offsets(self) -> np.ndarray:
        """Where a frame reads the cross-fade, in seconds from it: smoothing_taps points
        evenly inside the window, its ends (where the raised cosine is 0) left out."""
        n = self.smoothing_taps
        return (np.arange(n, dtype=np.float64) - (n - 1) / 2) * (self.smoothing_s / (n + 1))

    @property
    def kernel(self) -> np.ndarray:
        if self.smoothing_s == 0:
            return np.ones(1)
        k = np.cos(np.pi * self.offsets / self.smoothing_s) ** 2
        return k / k.sum()

    @property
    def reach(self) -> float:
        """How far from a frame its smoothed weights read the cross-fade (seconds)."""
        return float(self.offsets[-1]) if self.smoothing_s > 0 and self.smoothing_taps > 1 else 0.0


@lru_cache(maxsize=1)
def default_dynamics() -> Dynamics:
    return Dynamics.from_dict(bundled("dynamics.json", SCHEMA))


def smoothed_weights(landmarks, au_names: list[str], times: np.ndarray, dynamics: Dynamics,
                     held: np.ndarray, contact_degree: float, step: float,
                     end: float = math.inf) -> np.ndarray:
    """The cross-fade of ``landmarks`` at ``times`` (frames ``step`` seconds apart), averaged
    over the dynamics' window (float32, frames x AUs); ``held``: a mask of the AUs that
    contacts hold. What the paper's frames must show is blended back in smoothly: the
    average eases back to the cross-fade over ``ease_s`` around a contact's plateau (nothing
    but the contact on) and rest (before time 0, from ``end`` on), and the frame nearest each
    vowel target gets its shortfall back over the window's reach; a contact AU is never below
    the cross-fade."""
    if dynamics.reach == 0.0 or not len(times):
        return interpolate(landmarks, au_names, times)
    pad = reach_frames(dynamics, step)  # the targets a frame may take from
    ease = _frames(dynamics.ease_s, step)  # the plateaus and rest a frame eases toward
    margin = max(pad, ease)
    first = int(math.floor(times[0] / step + 0.5))
    grid = np.arange(first - margin, first + len(times) + margin, dtype=np.float64) * step
    flat, out = _windowed(landmarks, au_names, grid, dynamics)
    # inside a plateau only contact AUs are on, summing to the contact's degree; before the
    # line and after it, nothing
    plateau = (flat[:, ~held].max(axis=1, initial=0.0) == 0.0) & (
        flat[:, held].sum(axis=1) >= np.float32(contact_degree) - np.float32(1e-6))
    rest = (grid <= 0.0) | (grid >= end)
    _reach_targets(out, flat, landmarks, au_names, first - margin, pad, step, dynamics.reach)
    near = _gate(plateau | rest, ease, step, dynamics.ease_s)[:, None]
    out = flat + near * (out - flat)  # eased back to the cross-fade there
    out[:, held] = np.maximum(out[:, held], flat[:, held])
    np.clip(out, 0.0, 1.0, out=out)
    return out[margin:margin + len(times)].astype(np.float32)


#: at most this many frames' cross-fades are read in one call to interpolate: a stream's
#: short windows read every tap at once (one call's overhead instead of nine), a whole
#: take tap by tap (its nine-fold array would cost the memory of many frames)
ONE_CALL_ROWS = 4096


def _windowed(landmarks, au_names, grid: np.ndarray, dynamics: Dynamics):
    """The cross-fade at ``grid`` and its average over the window's taps (float64); each
    tap's cross-fade is the same whether read alone or with the others, so both ways give
    the same numbers."""
    offsets, kernel = dynamics.offsets, dynamics.kernel
    if len(grid) * len(offsets) <= ONE_CALL_ROWS:
        taps = interpolate(landmarks, au_names, np.concatenate([grid + o for o in offsets]))
        taps = taps.reshape(len(offsets), len(grid), -1)
        flat = taps[int(np.flatnonzero(offsets == 0.0)[0])]
        read = lambda i: taps[i]  # noqa: E731
    else:
        flat = interpolate(landmarks, au_names, grid)
        read = lambda i: (flat if offsets[i] == 0.0  # noqa: E731
                          else interpolate(landmarks, au_names, grid + offsets[i]))
    out = np.zeros(flat.shape, dtype=np.float64)
    for i, weight in enumerate(kernel):
        out += weight * read(i)
    return flat, out


def _gate(mask: np.ndarray, pad: int, step: float, reach: float) -> np.ndarray:
    """0 on the frames of ``mask``, rising to 1 along a smoothstep over ``reach`` seconds away
    from the nearest of them (only frames within ``pad`` are looked at): how much of the
    average a frame takes over the cross-fade."""
    n = len(mask)
    if not mask.any():
        return np.ones(n)
    distance = np.full(n, np.inf)
    for d in range(-pad, pad + 1):
        lo, hi = max(0, -d), min(n, n - d)
        hit = mask[lo + d:hi + d]
        distance[lo:hi] = np.where(hit, np.minimum(distance[lo:hi], abs(d) * step),
                                   distance[lo:hi])
    u = np.clip(distance / reach, 0.0, 1.0)
    return u * u * (3.0 - 2.0 * u)


def _reach_targets(out, flat, landmarks, au_names, first: int, pad: int, step: float,
                   reach: float) -> None:
    """At the frame nearest each vowel target the smoothing's shortfall (its AU below the
    cross-fade, another AU above it) is put back, and blended in over ``reach`` around it."""
    from ..landmark_set import LandmarkSet
    from ..tracks import LANDMARK_KINDS

    marks = LandmarkSet.from_landmarks(landmarks, au_names)
    vowel = (marks.kind == LANDMARK_KINDS.index("vowel")) & (marks.au >= 0)
    if not vowel.any():
        return
    rows = np.floor(marks.times[vowel] / step + 0.5).astype(np.int64) - first
    aus = marks.au[vowel]
    ok = (rows >= 0) & (rows < len(out))
    rows, aus = rows[ok], aus[ok]
    if not len(rows):
        return
    fix = np.minimum(flat[rows] - out[rows], 0.0)  # what neighbours carried in
    fix[np.arange(len(rows)), aus] = np.maximum(flat[rows, aus] - out[rows, aus], 0.0)
    for d in range(-pad, pad + 1):
        x = abs(d) * step / reach
        if x >= 1.0:
            continue
        bump = math.cos(0.5 * math.pi * x) ** 2
        at = rows + d
        inside = (at >= 0) & (at < len(out))
        np.add.at(out, at[inside], bump * fix[inside])


def held_mask(db, au_names, contact_groups) -> np.ndarray:
    """True for the AUs a contact holds: the transitions of the contact groups."""
    held = {db.transition(kind, group, vowel).action_unit
            for kind in ("VC", "CV") for group in contact_groups
            for vowel in db.vowel_centres}
    return np.array([name in held for name in au_names], dtype=bool)


def _frames(seconds: float, step: float) -> int:
    return int(math.ceil(seconds / step - 1e-9)) if seconds > 0 else 0


def reach_frames(dynamics: Dynamics, step: float) -> int:
    """Frames either side of a frame within the smoothing's reach."""
    return _frames(dynamics.reach, step)


def lookahead(dynamics: Dynamics, step: float) -> float:
    """How far past a frame its smoothed weights read the cross-fade (seconds): the targets
    within the reach and the plateaus within ``ease_s``, and the window around those."""
    if dynamics.reach == 0.0:
        return 0.0
    return max(reach_frames(dynamics, step), _frames(dynamics.ease_s, step)) * step \
        + dynamics.reach
