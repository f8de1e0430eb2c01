"""scipy's resample_poly, bit for bit, with numpy alone and a piece of the output at a time.

Importing scipy.signal for its resampler costs 79 MiB of resident memory, more than a
10-minute take's PCM; its filter (firwin, Kaiser window, beta 5) and its upfirdn loop are
simple enough to compute here with the same operations in the same order, so every
resampled sample is the very float scipy gives (the tests compare them for the common
rates).
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np

#: Resampled samples computed at a time (16 s at 16 kHz).
PIECE = 1 << 18

__all__ = ["PIECE", "kaiser_lowpass", "upfirdn", "resample_pieces"]


def kaiser_lowpass(numtaps: int, cutoff: float, beta: float = 5.0) -> np.ndarray:
    """scipy.signal.firwin(numtaps, cutoff, window=("kaiser", beta)): a windowed sinc, unit gain at DC."""
    alpha = 0.5 * (numtaps - 1)
    m = np.arange(0, numtaps, dtype=np.float64) - alpha
    h = cutoff * np.sinc(cutoff * m)
    h = h - 0.0 * np.sinc(0.0 * m)  # the band's lower edge, as firwin subtracts it
    n = np.arange(0, numtaps, dtype=np.float64)
    window = np.i0(beta * np.sqrt(1 - ((n - alpha) / alpha) ** 2.0)) / np.i0(np.float64(beta))
    h *= window
    h /= np.sum(h * np.cos(np.pi * m * 0.0))
    return h


def upfirdn_length(len_h: int, len_x: int, up: int, down: int) -> int:
    """The length of scipy's upfirdn output for these sizes."""
    return -(-((len_x - 1) * up + len_h) // down)


def upfirdn(h: np.ndarray, x: np.ndarray, up: int, down: int) -> np.ndarray:
    """scipy.signal.upfirdn(h, x, up, down) for float64 ``h`` and ``x`` (zero padding).

    Output n is the sum, from the oldest sample to the newest, of the P samples ending at
    x[n * down // up] times the flipped taps of phase (n * down) % up, started from 0.0:
    scipy's loop. Here output n = r + q * up sits at row r (its phase), column q, and each
    tap is one multiply-add over the whole grid, in scipy's order of taps.
    """
    taps = -(-len(h) // up)
    full = np.zeros(taps * up)
    full[:len(h)] = h
    flipped = full.reshape(taps, up).T[:, ::-1]  # flipped[t, k]: phase t, oldest sample first
    n_out = upfirdn_length(len(h), len(x), up, down)
    rows = min(up, n_out)
    columns = -(-n_out // rows)
    r = np.arange(rows)
    phase = (r * down) % up
    # padded index of the oldest sample of each output's window (x[i] is at i + taps - 1)
    start = (r * down) // up
    where = start[:, None] + np.arange(columns)[None, :] * down
    padded = np.zeros(int(where.max()) + taps)
    padded[taps - 1:taps - 1 + len(x)] = x
    acc = np.zeros((rows, columns))
    for k in range(taps):
        acc += padded[where + k] * flipped[phase, k][:, None]
    return acc.T.reshape(-1)[:n_out]


def resample_pieces(read, n_in: int, rate_in: int, rate_out: int):
    """scipy's resample_poly of the ``n_in`` samples ``read(a, b)`` returns, as float32 pieces.

    The filter, padding and kept span are resample_poly's; each piece is upfirdn over the
    input its filter windows cover, from a multiple of ``down`` so the phases line up.
    """
    ratio = Fraction(int(rate_out), int(rate_in))
    up, down = ratio.numerator, ratio.denominator
    n_out = -(-(n_in * up) // down)
    max_rate = max(up, down)
    half_len = 10 * max_rate
    h = kaiser_lowpass(2 * half_len + 1, 1.0 / max_rate)
    h *= up
    n_pre_pad = down - half_len % down
    n_post_pad = 0
    n_pre_remove = (half_len + n_pre_pad) // down
    while upfirdn_length(len(h) + n_pre_pad + n_post_pad, n_in, up, down) < n_out + n_pre_remove:
        n_post_pad += 1
    h = np.concatenate((np.zeros(n_pre_pad), h, np.zeros(n_post_pad)))
    for k0 in range(n_pre_remove, n_pre_remove + n_out, PIECE):
        k1 = min(k0 + PIECE, n_pre_remove + n_out)
        a = max(0, -(-(k0 * down - (len(h) - 1)) // up)) // down * down
        b = min(n_in, (k1 - 1) * down // up + 1)
        c = a * up // down
        y = upfirdn(h, np.asarray(read(a, b), dtype=np.float64), up, down)
        piece = y[k0 - c:k1 - c]
        if len(piece) != k1 - k0:  # pragma: no cover - the spans above always cover the piece
            raise AssertionError("resampled piece is short")
        yield piece.astype(np.float32)
