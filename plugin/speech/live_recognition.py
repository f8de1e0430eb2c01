"""PocketSphinx's phone loop fed as the audio comes: a phone is final once the decoder has heard a fixed lookahead beyond it.

The decoder is recognition.py's (speech/phone_loop.py: the same acoustic model, phone
bigram and weight, from data/recognition.json), fed in fixed blocks of ``BLOCK_S`` whatever the chunks the audio
arrives in, so the phones depend only on the samples. After each block the decoder's best
path so far (its partial hypothesis, with segments) is read; the segments that end at least
``live_lookahead_s`` before the audio decoded so far are taken as final, in order, and never
change afterwards. Decoding a whole take the same way (``decode_in_blocks``) gives the very
segments a stream of it gives.
"""

from __future__ import annotations

from .alignment import DECODER_RATE, FRAME
from .phone_loop import parameters, phone_loop

#: the decoder is fed this much audio at a time (a multiple of its 10 ms frame)
BLOCK_S = 0.02
_BLOCK_BYTES = int(round(BLOCK_S * DECODER_RATE)) * 2
_FRAME_SAMPLES = int(round(FRAME * DECODER_RATE))

__all__ = ["BLOCK_S", "LiveDecoder", "decode_in_blocks", "lookahead_s"]


def lookahead_s() -> float:
    """Seconds of audio the decoder must have heard beyond a segment before it is final."""
    return float(parameters()["live_lookahead_s"])


class LiveDecoder:
    """One utterance of 16 kHz 16-bit mono PCM, decoded as it comes.

    ``feed(pcm)`` returns the (decoder label, start, end) segments that became final;
    ``finish()`` the rest, once the utterance has ended. Segments are gap-free from 0.
    """

    def __init__(self):
        self._d = phone_loop()
        self._d.start_utt()
        self._held = bytearray()
        self._lookahead = int(round(lookahead_s() / FRAME))
        self._samples = 0       # samples given to the decoder
        self._final_end = 0     # the end (in decoder frames) of the last final segment
        self._path_at = -1      # the samples decoded when hyp() last made the path
        self.finished = False

    @property
    def heard_s(self) -> float:
        """Seconds of audio given to the decoder."""
        return self._samples / DECODER_RATE

    def feed(self, pcm: bytes) -> list[tuple[str, float, float]]:
        self._held += pcm
        out: list[tuple[str, float, float]] = []
        whole = len(self._held) - len(self._held) % _BLOCK_BYTES
        for at in range(0, whole, _BLOCK_BYTES):
            self._d.process_raw(bytes(self._held[at:at + _BLOCK_BYTES]), full_utt=False)
            self._samples += _BLOCK_BYTES // 2
            out += self._take(self._samples // _FRAME_SAMPLES - self._lookahead)
        del self._held[:whole]
        return out

    def finish(self) -> list[tuple[str, float, float]]:
        """End the utterance: the rest of its segments (the decoder's final path past the
        last final segment)."""
        if self.finished:
            return []
        if self._held:
            self._d.process_raw(bytes(self._held), full_utt=False)
            self._samples += len(self._held) // 2
            self._held.clear()
        self._d.end_utt()
        self.finished = True
        return self._take(None)

    def partial(self) -> list[tuple[str, float, float]]:
        """The segments of the current best path after the last final one: what the decoder
        thinks so far of the audio not yet final (they may still change; nothing is made
        final)."""
        if self.finished or self._samples // _FRAME_SAMPLES <= self._final_end:
            return []
        self._hyp()
        return self._segments(None)[0]

    def _hyp(self) -> None:
        """The partial hypothesis of the audio decoded so far (seg() then walks its path),
        made once for each block."""
        if self._path_at != self._samples:
            self._d.hyp()
            self._path_at = self._samples

    def _take(self, limit: int | None) -> list[tuple[str, float, float]]:
        """Segments of the current best path that end by ``limit`` frames (None: all),
        after the last final one; the first is cut to start where that one ended."""
        if limit is not None and limit <= self._final_end:
            return []
        if limit is not None:
            self._hyp()
        out, self._final_end = self._segments(limit)
        return out

    def _segments(self, limit: int | None) -> tuple[list[tuple[str, float, float]], int]:
        """The path's segments after the last final one that end by ``limit`` frames, and
        the end of the last of them (seg() walks the path hyp() or end_utt() last made)."""
        out = []
        final_end = self._final_end
        for s in self._d.seg() or ():
            end = s.end_frame + 1
            if end <= final_end:
                continue
            if limit is not None and end > limit:
                break
            start = max(s.start_frame, final_end)
            if start > final_end:  # a gap on the path: silence
                out.append(("SIL", final_end * FRAME, start * FRAME))
            out.append((s.word, start * FRAME, end * FRAME))
            final_end = end
        return out, final_end


def decode_in_blocks(pcm: bytes) -> list[tuple[str, float, float]]:
    """The segments a stream of ``pcm`` gives, decoded at once (recognition.json
    ``decoding: blocks``)."""
    live = LiveDecoder()
    return live.feed(pcm) + live.finish()
