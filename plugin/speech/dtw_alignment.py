"""A take aligned to its transcript in any eSpeak NG language: DTW against eSpeak NG's own reading.

eSpeak NG speaks the transcript in the take's language, so every phone's time in that
synthetic reading is known from its phoneme events. Both signals become MFCC frames (a
log-mel spectrum and its cosine transform, mean and variance normalised per signal, so
a different voice, pitch and level weigh less than what is said); dynamic time warping
finds the cheapest monotonic path between the two frame sequences inside a band around
the straight line, and each synthetic phone boundary is carried to the take's frames
the path matches it with. This is the method of aeneas and of DTW-based forced alignment
(Sakoe and Chiba 1978 for the band; Müller 2007, Information Retrieval for Music and
Motion, ch. 4, for the recurrence), written here on numpy and scipy.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import numpy as np

from ..errors import InputError, SpeechError
from ..phonemes import PAUSE
from ..utterance import Phone, build
from .audio import Audio

TOP_HZ = 7800.0  # the mel bands' top: under the Nyquist frequency of 16 kHz audio
HOP_S = 0.01  # one frame every 10 ms
WINDOW_S = 0.025
MEL_BANDS = 40
CEPSTRA = 13
#: the band's half-width: this share of the longer signal, and at least BAND_MIN_S
BAND_SHARE = 0.2
BAND_MIN_S = 1.0
#: the cost matrix is kept under this many cells (float32): a longer take is matched on
#: frames decimated by the smallest factor that fits, so memory stays bounded
MAX_CELLS = 4_000_000
#: the alignment's confidence is its rank (Warp.rank) rescaled from chance (0.5: the
#: matched frames no better than the band's others) to 1. Measured: eSpeak NG against
#: itself in another voice variant, pitch and rate 0.58-0.64 with the right transcript,
#: 0.47 with half its words wrong, 0.24-0.36 with another sentence; a human reading
#: (the Harvard sentences, en-us) 0.44 with its transcript, 0.25 with a wrong one
MIN_CONFIDENCE = 0.35


@dataclass(frozen=True)
class Warp:
    """The matched frames of two signals: ``path`` rows are (synthetic, take) frame indices."""

    path: np.ndarray
    hop: float  # seconds a frame
    #: the mean share of the band's frames in a synthetic frame's row that match it worse
    #: than the path's frame does: near 1 when each frame found its counterpart
    rank: float


def features(samples: np.ndarray, rate: int, hop: float = HOP_S,
             top_hz: float = TOP_HZ) -> np.ndarray:
    """MFCC frames and their deltas (frames x 2 CEPSTRA) of mono float samples, each
    coefficient normalised; the mel bands run from 60 Hz to ``top_hz``."""
    from scipy.fft import dct

    # framed at the signal's own rate (no resampling): given the same top_hz, the mel
    # bands cover the same frequencies at any rate, so the two signals compare alike
    x = np.asarray(samples, dtype=np.float64)
    step, size = int(round(hop * rate)), int(round(WINDOW_S * rate))
    n_fft = 1 << (size - 1).bit_length()
    if len(x) < size:
        x = np.pad(x, (0, size - len(x)))
    count = 1 + (len(x) - size) // step
    index = np.arange(size)[None, :] + step * np.arange(count)[:, None]
    frames = x[index] * np.hamming(size)
    power = np.abs(np.fft.rfft(frames, n_fft)) ** 2
    mel = np.log(power @ _mel_filters(n_fft, rate, min(top_hz, rate / 2.0)).T + 1e-10)
    cep = dct(mel, type=2, axis=1, norm="ortho")[:, :CEPSTRA]
    # the deltas weigh change over level: where a phone starts more than how it sounds
    both = np.hstack([cep, np.gradient(cep, axis=0)])
    return ((both - both.mean(axis=0)) / (both.std(axis=0) + 1e-8)).astype(np.float32)


@cache
def _mel_filters(n_fft: int, rate: int, top: float) -> np.ndarray:
    def mel(f):
        return 2595.0 * np.log10(1.0 + f / 700.0)

    def hz(m):
        return 700.0 * (10.0 ** (m / 2595.0) - 1.0)

    edges = hz(np.linspace(mel(60.0), mel(top), MEL_BANDS + 2))
    bins = np.fft.rfftfreq(n_fft, 1.0 / rate)
    out = np.zeros((MEL_BANDS, len(bins)))
    for b in range(MEL_BANDS):
        lo, mid, hi = edges[b:b + 3]
        out[b] = np.clip(np.minimum((bins - lo) / (mid - lo), (hi - bins) / (hi - mid)), 0, None)
    return out


def warp(a: np.ndarray, b: np.ndarray, hop: float = HOP_S) -> Warp:
    """The cheapest monotonic path from (0, 0) to the last frames of ``a`` and ``b``
    (steps of one frame in either signal or both), inside a Sakoe-Chiba band around the
    line between the corners. Row by row: within a row the recurrence
    D[j] = c[j] + min(D[j-1], up[j]) is a running minimum of (up - S) plus S, S the
    running sum of the row's costs, so each row is a few numpy operations."""
    n, m = len(a), len(b)
    factor = 1
    while (n // factor) * (m // factor) > MAX_CELLS:
        factor += 1
    if factor > 1:
        a, b = _decimated(a, factor), _decimated(b, factor)
        n, m, hop = len(a), len(b), hop * factor
    band = max(BAND_SHARE * max(n, m), BAND_MIN_S / hop)
    centre = np.arange(n) * ((m - 1) / max(n - 1, 1))
    lo = np.clip(np.floor(centre - band), 0, m - 1).astype(np.int64)
    hi = np.clip(np.ceil(centre + band) + 1, 1, m).astype(np.int64)
    # squared distances by the expansion |a|^2 + |b|^2 - 2ab, float32 to halve the memory
    aa = (a * a).sum(axis=1)[:, None]
    bb = (b * b).sum(axis=1)[None, :]
    cost = np.sqrt(np.maximum(aa + bb - 2.0 * (a @ b.T), 0.0)).astype(np.float32)
    inside = (np.arange(m)[None, :] >= lo[:, None]) & (np.arange(m)[None, :] < hi[:, None])
    total = np.full((n, m), np.inf, dtype=np.float32)
    row = np.full(m, np.inf)
    for i in range(n):
        c = np.full(m, np.inf)
        c[lo[i]:hi[i]] = cost[i, lo[i]:hi[i]]
        if i == 0:
            up = np.full(m, np.inf)
            up[0] = 0.0
        else:
            diag = np.concatenate([[np.inf], row[:-1]])
            up = np.minimum(row, diag)
        s = np.cumsum(np.where(np.isfinite(c), c, 0.0))
        with np.errstate(invalid="ignore"):
            run = np.minimum.accumulate(np.where(np.isfinite(c), up + c - s, np.inf))
        row = np.where(np.isfinite(c), run + s, np.inf)
        total[i] = row
    if not np.isfinite(total[-1, -1]):
        raise SpeechError("the take and its transcript's synthesis could not be matched "
                          "within the alignment band")
    path = _backtrack(total, cost)
    matched = cost[path[:, 0], path[:, 1]]
    # how much better each matched pair is than the rest of its synthetic frame's band
    beaten = (cost[path[:, 0]] > matched[:, None]) & inside[path[:, 0]]
    rank = float((beaten.sum(axis=1) / (hi - lo)[path[:, 0]]).mean())
    return Warp(path * factor, hop / factor, rank)


def _decimated(x: np.ndarray, factor: int) -> np.ndarray:
    n = len(x) // factor
    return x[:n * factor].reshape(n, factor, -1).mean(axis=1)


def _backtrack(total: np.ndarray, cost: np.ndarray) -> np.ndarray:
    i, j = total.shape[0] - 1, total.shape[1] - 1
    out = [(i, j)]
    while i > 0 or j > 0:
        if i == 0:
            j -= 1
        elif j == 0:
            i -= 1
        else:
            moves = (total[i - 1, j - 1], total[i - 1, j], total[i, j - 1])
            k = int(np.argmin(moves))
            i, j = (i - 1, j - 1) if k == 0 else (i - 1, j) if k == 1 else (i, j - 1)
        out.append((i, j))
    return np.array(out[::-1], dtype=np.int64)


def carry(times: np.ndarray, w: Warp) -> np.ndarray:
    """Times in the first signal carried to the second: the mean of the second's frames
    the path matches with the first's frame at each time."""
    frames = np.asarray(times) / w.hop
    first, second = w.path[:, 0].astype(np.float64), w.path[:, 1].astype(np.float64)
    # the mean take frame of every synthetic frame, then linear between frames
    keys, start = np.unique(first, return_index=True)
    sums = np.add.reduceat(second, start)
    counts = np.diff(np.append(start, len(second)))
    return np.interp(frames, keys, sums / counts) * w.hop


@dataclass(frozen=True)
class DtwAlignment:
    """What ``align`` made, in the shape of speech.alignment.Alignment for the commands."""

    utterance: object
    words: tuple
    phones: tuple[tuple[str, float, float], ...]
    confidence: float
    added_words: dict
    warnings: tuple[str, ...] = ()


def align(audio: Audio, transcript: str, language: str, *, unknown: str = "error",
          source: str = "", min_confidence: float = MIN_CONFIDENCE) -> DtwAlignment:
    """Align ``transcript`` (in eSpeak NG language ``language``) to ``audio``."""
    from .alignment import AlignedWord
    from .synthesis import speak

    where = source or audio.source or None
    if audio.frames == 0 or audio.duration < 0.1:
        raise InputError("the audio is too short to hold speech", where)
    if audio.rms() < 1e-4:
        raise SpeechError("the audio is silent: nothing to align the transcript to", where)
    spoken = speak(transcript, voice=language, unknown=unknown, source=where or "transcript")
    synth = spoken.audio
    # the bands both signals hold: an 8 kHz take is compared under its 4 kHz
    top = min(TOP_HZ, synth.rate / 2.0, audio.rate / 2.0)
    a = features(synth.samples, synth.rate, top_hz=top)
    b = features(audio.mono().samples, audio.rate, top_hz=top)
    w = warp(a, b)
    confidence = max(0.0, min(1.0, 2.0 * w.rank - 1.0))
    if confidence < min_confidence:
        raise SpeechError(
            f"the audio does not match the transcript: alignment confidence {confidence:.2f} "
            f"(below {min_confidence:g}) for its {language} reading by eSpeak NG; check that "
            "the transcript is the words spoken, in order, and the language is the take's",
            where)
    phones = spoken.utterance.phones
    edges = np.array([p.start for p in phones] + [phones[-1].end])
    moved = carry(edges, w)
    moved[0], moved[-1] = 0.0, audio.duration
    moved = _increasing(np.clip(moved, 0.0, audio.duration), audio.duration)
    out = [Phone(p.symbol, float(moved[k]), float(moved[k + 1]), p.stress, p.word, p.label,
                 where=f"{p.label or p.symbol} {moved[k]:.2f}-{moved[k + 1]:.2f} s")
           for k, p in enumerate(phones)]
    words = spoken.utterance.words
    aligned = []
    for k, word in enumerate(words):
        mine = [p for p in out if p.word == k]
        if mine:
            aligned.append(AlignedWord(word, mine[0].start, mine[-1].end, confidence))
    utterance = build(out, words=list(words), text=transcript,
                      source=source or audio.source or "sync", unknown=unknown,
                      meta={"aligner": "dtw-espeak-ng", "language": language,
                            "confidence": round(confidence, 4)})
    table = tuple((p.label or p.symbol if p.symbol != PAUSE else "SIL", p.start, p.end)
                  for p in out)
    return DtwAlignment(utterance, tuple(aligned), table, confidence, {})


#: the shortest phone the carried boundaries leave (a warp can bunch boundaries together)
MIN_PHONE_S = 0.005


def _increasing(edges: np.ndarray, end: float) -> np.ndarray:
    out = np.maximum.accumulate(edges)
    n = len(out) - 1
    for k in range(1, n + 1):
        out[k] = max(out[k], out[k - 1] + MIN_PHONE_S)
    for k in range(n - 1, -1, -1):  # pulled back where the minimum pushed past the end
        out[k] = min(out[k], out[k + 1] - MIN_PHONE_S)
    out[-1] = end
    return out
