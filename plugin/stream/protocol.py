"""The stream protocol: client messages checked against data/stream-protocol.schema.json,
and a Session that answers them with server messages (ready, frame, audio, error, end).

`diviseme stream` (JSON lines) and `diviseme serve` (WebSocket) both run a Session per
client; it never raises for what a client sends: every problem is an error message
naming the field, and the session goes on.
"""

from __future__ import annotations

import base64
import time
from functools import lru_cache

from ..datafiles import bundled
from ..errors import DivisemeError, InputError, UnknownPhonemeError
from ..utterance import GAP_TOLERANCE
from .message_checks import BadValue, field_name, first_problem, loads, quote, utf8

SCHEMA = "diviseme.StreamProtocol"
PROTOCOL = f"{SCHEMA}.1"
CLIENT_TYPES = ("text", "phonemes", "listen", "pcm", "end", "reset")
#: phones that may wait for their frames (a memory bound: behind its last frame a stream
#: holds at most lipsync.KEEP_BEHIND phones, however long the utterance)
MAX_PENDING_PHONES = 512
#: the largest client message, in bytes (a phonemes message of 4096 phones fits)
MAX_MESSAGE = 1 << 20
#: seconds of audio in one audio message
AUDIO_CHUNK_S = 0.1
#: the sample rate of live audio (listen messages)
RATE = 16000
#: provisional frames are left out of the answer to a chunk answered this many seconds later
#: than the earliest the audio so far allowed: a server behind its clients sheds them (they
#: would come too late to be of use) rather than fall further behind
PROVISIONAL_SHED_S = 0.1
#: provisional frames are made once the audio has passed this many frames not yet sent
#: provisionally (each making costs a fork of the stream and its end: at 2, half the CPU of
#: making them at every frame, for at most one frame's more wait)
PROVISIONAL_EVERY = 2

__all__ = ["MAX_MESSAGE", "PROTOCOL", "ProtocolError", "Session", "check_client", "schema"]


class ProtocolError(InputError):
    """A client message that cannot be used; ``field`` is its JSON path (phones[3].start)."""

    def __init__(self, message: str, field: str | None = None):
        self.field = field
        super().__init__(message, field)


@lru_cache(maxsize=1)
def schema() -> dict:
    return bundled("stream-protocol.schema.json", SCHEMA)


@lru_cache(maxsize=1)
def _max_phone() -> int:
    return schema()["$defs"]["phone"]["properties"]["phone"]["maxLength"]


@lru_cache(maxsize=8)
def _validator(name: str):
    import jsonschema

    doc = schema()
    root = {"$defs": doc["$defs"], "$ref": f"#/$defs/{name}"}
    return jsonschema.Draft202012Validator(root)


def _path(error) -> str | None:
    out = ""
    for part in error.absolute_path:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out or None


def check(message, name: str) -> None:
    """Raise ProtocolError naming the first field of ``message`` that ``$defs/name`` refuses."""
    errors = sorted(_validator(name).iter_errors(message), key=lambda e: list(e.absolute_path))
    if errors:
        e = errors[0]
        field = _path(e)
        text = _schema_text(e)
        if e.validator == "required":
            missing = e.message.split("'")[1] if "'" in e.message else None
            field = f"{field}.{missing}" if field and missing else (missing or field)
        elif e.validator == "additionalProperties" and isinstance(e.instance, dict):
            known = e.schema.get("properties", {})
            extra = next(k for k in e.instance if k not in known)
            name = field_name(extra)
            field = f"{field}.{name}" if field else name
            text = (f"{quote(extra)} is not allowed here (the fields are "
                    f"{', '.join(known)})")
        raise ProtocolError(f"{field or 'message'}: {text}", field)


def _schema_text(error) -> str:
    """jsonschema's message with the refused value quoted short (it shows its whole repr)."""
    text = error.message
    shown = repr(error.instance)
    if text.startswith(shown):
        text = quote(error.instance) + text[len(shown):]
    if error.validator == "maxLength" and isinstance(error.instance, str):
        text += f" (at most {error.validator_value} characters)"
    return text


def check_client(line: str | bytes | dict) -> dict:
    """A client message parsed and checked; raises ProtocolError."""
    if isinstance(line, dict):
        message = line
    else:
        try:
            message = loads(line)
        except BadValue as exc:
            raise ProtocolError(exc.message, exc.field) from None
        except (ValueError, UnicodeDecodeError) as exc:
            raise ProtocolError(f"not valid JSON: {exc}") from None
    if not isinstance(message, dict):
        raise ProtocolError("a message must be a JSON object with a 'type'")
    kind = message.get("type")
    if type(kind) is not str or kind not in CLIENT_TYPES:
        raise ProtocolError(f"type {quote(kind)}: use one of {', '.join(CLIENT_TYPES)}", "type")
    if not (kind == "phonemes" and _plain_phonemes(message)):
        problem = first_problem(message)
        if problem is not None:
            raise ProtocolError(problem.message, problem.field)
        check(message, kind)
    return message


_PHONE_KEYS = frozenset(("phone", "start", "end", "stress", "word", "word_index"))


def _seconds(x) -> bool:
    return type(x) in (int, float) and 0 <= x <= 86400


def _plain_phonemes(message: dict) -> bool:
    """True for a phonemes message that the schema takes, checked quickly (the common case);
    anything else goes through the schema, which names what is wrong."""
    phones = message.get("phones")
    if len(message) != 2 or type(phones) is not list or len(phones) > 4096:
        return False
    for p in phones:
        if type(p) is not dict or not _PHONE_KEYS.issuperset(p):
            return False
        phone = p.get("phone")
        if type(phone) is not str or not 0 < len(phone) <= _max_phone() or not phone.isascii() \
                or not _seconds(p.get("start")) or not _seconds(p.get("end")):
            return False
        if "stress" in p and p["stress"] not in (0, 1, 2) or type(p.get("stress", 0)) is not int:
            return False
        if "word" in p and (type(p["word"]) is not str or not utf8(p["word"])):
            return False
        if "word_index" in p and (type(p["word_index"]) is not int or p["word_index"] < 0):
            return False
    return True


#: the longest error message: values are quoted short where they are named (QUOTE_CHARS);
#: this bounds the rest, whatever an error of a lower layer repeats of its input
MAX_ERROR_CHARS = 400


def error_message(exc: DivisemeError, field: str | None = None) -> dict:
    field = getattr(exc, "field", None) or field
    text = exc.message
    if len(text) > MAX_ERROR_CHARS:
        text = text[:MAX_ERROR_CHARS - 30] + f"... ({len(text)} characters)"
    return {"type": "error", "field": field, "message": text}


def _failure(exc: Exception) -> dict:
    """The error for a defect met while answering: the session drops its utterance and
    goes on (a message must never end it)."""
    return {"type": "error", "field": None,
            "message": f"the server could not answer this message ({type(exc).__name__}); "
                       "its utterance is dropped and the session goes on"}


class Session:
    """One client's utterances: messages in, server messages out (frames as they become final).

    ``max_ahead_s``: how far (in the utterance's own time) phones may run ahead of the wall
    clock since the utterance's first phones came (None: no limit, for pipes).
    """

    def __init__(self, settings=None, *, living_head: bool = True,
                 max_pending: int = MAX_PENDING_PHONES,
                 max_ahead_s: float | None = None, clock=time.monotonic):
        from .lipsync import Stream

        self._make = lambda: Stream(settings, living_head=living_head)
        self.stream = self._make()
        self.settings = self.stream.settings
        self.max_pending = max_pending
        self.max_ahead_s, self.clock = max_ahead_s, clock
        self._t0 = None
        self._sent = 0
        self.listening = None  # audio_in.AudioIn while an utterance of live audio is open
        self.provisional = False  # the open listen asked for provisional frames
        self._provisional_to = -1  # the last frame index provisional frames were sent to
        self._lead = None  # the least (clock - audio heard) so far: the client's start

    @property
    def open(self) -> bool:
        """True while an utterance has phones or audio and has not ended."""
        return self.listening is not None or bool(self.stream.phones) and not self.stream.ended

    def ready(self) -> dict:
        s = self.stream
        lat = s.latency
        out = {"type": "ready", "protocol": PROTOCOL,
               "fps": f"{s.fps.numerator}/{s.fps.denominator}", "start_frame": s.start_frame,
               "method": s.method, "au_names": list(s.au_names),
               "latency": {"bound_s": lat.bound_s, "rule": lat.rule},
               "max_pending_phones": self.max_pending}
        if s.joint_names:
            out["joint_names"] = list(s.joint_names)
        return out

    def handle(self, line) -> list[dict]:
        """The server's answer to one client message (a JSON text or a parsed object)."""
        return list(self.answers(line))

    def answers(self, line):
        """``handle``'s answer message by message, as each is made: a text message's audio
        and frames come while eSpeak NG is still speaking the line. Closing the generator
        early stops the synthesis."""
        try:
            message = check_client(line)
        except ProtocolError as exc:
            yield error_message(exc)
            return
        except Exception as exc:  # a defect of the checks: answered, never raised
            yield _failure(exc)
            return
        try:
            if message["type"] == "text":
                yield from self._answer_text(message)
            else:
                yield from self._answer(message)
        except Exception as exc:  # a defect: the client gets an error and a fresh utterance
            self._restart()
            yield _failure(exc)
            yield self.ready()

    def _answer(self, message: dict) -> list[dict]:
        kind = message["type"]
        try:
            if kind == "phonemes":
                if self.listening is not None:
                    return [_listening_error("phonemes")]
                return self._phonemes(message["phones"])
            if kind == "listen":
                return self._listen(message)
            if kind == "pcm":
                return self._pcm_text(message["data"])
            if kind == "end":
                return self._end_listening() if self.listening is not None else self._end()
            self._restart()
            return [self.ready()]
        except DivisemeError as exc:
            self._restart()
            return [error_message(exc), self.ready()]

    def _answer_text(self, message: dict):
        try:
            yield from self._text(message)
        except DivisemeError as exc:
            self._restart()
            yield error_message(exc, _text_field(exc))
            yield self.ready()

    def drop(self) -> None:
        """Drop the current utterance, as ``reset`` does (a transport that stops a line)."""
        self._restart()

    def _restart(self) -> None:
        self.stream = self._make()
        self._t0 = None
        self._sent = 0
        self.listening = None
        self.provisional = False
        self._provisional_to = -1
        self._lead = None

    # -- live audio -------------------------------------------------------------------

    def _listen(self, message: dict) -> list[dict]:
        from .audio_in import RATES, AudioIn

        if self.open:
            return [{"type": "error", "field": "type", "message": "listen while an utterance "
                     "is open: send end or reset first"}]
        rate = message["rate"]
        if rate not in RATES:
            accepted = " or ".join(f"{r} Hz" for r in RATES)
            return [{"type": "error", "field": "rate", "message":
                     f"{rate} Hz is not taken: live audio comes at {accepted} (16-bit mono "
                     "little-endian PCM); resample it before sending"}]
        self.listening = AudioIn()
        self.provisional = bool(message.get("provisional", False))
        if self.provisional:
            from ..speech.live_recognition import lookahead_s

            # frames sent provisionally are sent again while they lie within the decoder's
            # lookahead of the audio heard (where its partial path still changes)
            self._revise = int(round(lookahead_s() / self.stream.step))
        self._t0 = self.clock()
        return []

    def pcm(self, data: bytes) -> list[dict]:
        """The answer to a chunk of live audio (a WebSocket binary message): the frames it
        made final, or one error; never raises."""
        try:
            return self._pcm(data)
        except DivisemeError as exc:
            self._restart()
            return [error_message(exc), self.ready()]
        except Exception as exc:  # a defect: the client gets an error and a fresh utterance
            self._restart()
            return [_failure(exc), self.ready()]

    def _pcm_text(self, data: str) -> list[dict]:
        import binascii

        try:
            raw = base64.b64decode(data, validate=True)
        except (binascii.Error, ValueError):
            return [{"type": "error", "field": "data",
                     "message": "not valid base64: give the PCM bytes base64-encoded"}]
        return self._pcm(raw)

    def _pcm(self, data: bytes) -> list[dict]:
        live = self.listening
        if live is None:
            return [{"type": "error", "field": None, "message":
                     "audio before listen: send {\"type\": \"listen\", \"rate\": 16000} "
                     "first, then 16-bit PCM"}]
        if len(data) % 2:
            return [{"type": "error", "field": None, "message":
                     f"{len(data)} bytes is not a whole number of 16-bit samples (an even "
                     "number of bytes): the chunk is dropped"}]
        if self.max_ahead_s is not None:
            end = (live.samples + len(data) // 2) / RATE
            elapsed = self.clock() - self._t0
            if end > elapsed + self.max_ahead_s:
                return [{"type": "error", "field": None, "message":
                         f"the audio would reach {end:.2f} s, {end - elapsed:.2f} s ahead of "
                         f"real time (at most {self.max_ahead_s:g} s ahead): send it as it is "
                         "heard; the chunk is dropped"}]
        phones = live.feed(data)
        out = self._phonemes(phones) if phones else []
        if self.provisional and self.listening is live and not self._behind(live):
            out += self._provisional_frames(live)
        return out

    def _behind(self, live) -> bool:
        """True when this chunk is answered more than PROVISIONAL_SHED_S later than the
        audio so far allowed (its arrival, were the answers as fast as the audio)."""
        lead = self.clock() - live.seconds
        if self._lead is None or lead < self._lead:
            self._lead = lead
        return lead - self._lead > PROVISIONAL_SHED_S

    def _provisional_frames(self, live) -> list[dict]:
        """Frames after the last final one up to the audio heard, made on a fork of the
        stream from the held phone and the decoder's partial segments, the last going on for
        the decoder's lookahead past the audio; marked provisional (final frames for the same
        times replace them). Sent once the audio has passed PROVISIONAL_EVERY frames not yet
        sent provisionally: those, and those sent before within the decoder's lookahead of
        them (the rest keep their last values until their final frames come)."""
        stream = self.stream
        last = int(live.seconds / stream.step + 1e-9)  # the last frame the audio has reached
        if last < self._provisional_to + PROVISIONAL_EVERY or last < stream.next_frame:
            return []
        first = max(stream.next_frame, self._provisional_to + 1 - self._revise)
        try:
            run = stream.ended_with(live.provisional(beyond=self._revise * stream.step),
                                    first, max(last + 1 - first, 0))
        except InputError:  # pragma: no cover - the recogniser's phones are in order
            return []
        self._provisional_to = last
        out = []
        for frame in run:
            message = frame.to_message()
            message["provisional"] = True
            out.append(message)
        return out

    def _end_listening(self) -> list[dict]:
        phones = self.listening.finish()
        out = self._phonemes(phones) if phones else []
        if out and out[-1]["type"] == "ready":  # the utterance was dropped (too many phones)
            return out
        self.listening = None
        if not self.stream.phones:
            self._restart()
            return out + [{"type": "error", "field": "type", "message": "end without audio: "
                           "nothing to end"}, self.ready()]
        return out + self._end()

    def _frames(self, frames) -> list[dict]:
        self._sent += len(frames)
        return [f.to_message() for f in frames]

    def _phonemes(self, phones: list[dict]) -> list[dict]:
        stream = self.stream
        if stream.ended:  # pragma: no cover - a new stream starts after every end
            self._restart()
            stream = self.stream
        if self._t0 is None:
            self._t0 = self.clock()
        out: list[dict] = []
        for i, item in enumerate(phones):
            field = f"phones[{i}]"
            problem = self._problem(item, field)
            if problem is not None:
                out.append(problem)
                break
            try:
                stream.add(item["phone"], item["start"], item["end"], item.get("stress"),
                            item.get("word"), item.get("word_index"))
            except UnknownPhonemeError as exc:
                out.append(error_message(exc, f"{field}.phone"))
                break
            except InputError as exc:
                out.append(error_message(exc, f"{field}.end"))
                break
        frames = self._frames(stream.advance())
        out = frames + out
        pending = stream.pending()
        if pending > self.max_pending:
            self._restart()
            out.append({"type": "error", "field": "phones",
                        "message": f"{pending} phones wait for their frames (at most "
                                   f"{self.max_pending}): the utterance is dropped; end "
                                   "utterances or send vowels and pauses"})
            out.append(self.ready())
        return out

    def _problem(self, item: dict, field: str) -> dict | None:
        """An error message for a phone that breaks the order or the limits, else None."""
        stream = self.stream
        previous = stream.checker.previous_end
        if item["start"] < previous - GAP_TOLERANCE:
            return {"type": "error", "field": f"{field}.start",
                    "message": f"starts at {item['start']:g} s, before the previous phone ends "
                               f"({previous:g} s): phones must be in order and not overlap"}
        if item["end"] <= item["start"]:
            return {"type": "error", "field": f"{field}.end",
                    "message": f"ends at {item['end']:g} s, not after its start "
                               f"({item['start']:g} s)"}
        if self.max_ahead_s is not None:
            elapsed = self.clock() - self._t0
            if item["end"] > elapsed + self.max_ahead_s:
                return {"type": "error", "field": f"{field}.end",
                        "message": f"ends at {item['end']:g} s, {item['end'] - elapsed:.2f} s "
                                   f"ahead of real time (at most {self.max_ahead_s:g} s ahead): "
                                   "send phones as they are spoken"}
        return None

    def _end(self) -> list[dict]:
        stream = self.stream
        if not stream.phones:
            return [{"type": "error", "field": "type", "message": "end without phones: "
                     "nothing to end"}]
        out = self._frames(stream.end())
        first = stream.start_frame
        out.append({"type": "end", "frames": self._sent, "first_frame": first,
                    "last_frame": first + self._sent - 1})
        self._restart()
        out.append(self.ready())
        return out

    def _text(self, message: dict):
        """Speak a line: its audio in chunks, each followed by the frames it made final."""
        if self.listening is not None:
            yield _listening_error("text")
            return
        if self.open:
            yield {"type": "error", "field": "type",
                   "message": "text while an utterance of phonemes is open: send end or reset "
                              "first"}
            return
        from ..speech.synthesis import LiveSpeech

        live = LiveSpeech(message["text"], voice=message.get("voice", "en"),
                          rate=message.get("rate"), unknown=self.settings.source.unknown,
                          source="text message")
        yield from self.speak_live(live)

    def speak(self, speech):
        """Server messages for a spoken line: audio chunks and the frames the phones that
        have sounded by each chunk's end make final, then end."""
        import numpy as np

        u = speech.utterance
        audio = speech.audio
        pcm = np.clip(np.round(np.asarray(audio.samples, dtype=np.float64) * 32768.0),
                      -32768, 32767).astype("<i2")
        yield from self._spoken([(audio.rate, pcm, list(u.phones))], u.words)

    def speak_live(self, live):
        """``speak``'s messages for a line being spoken (speech.synthesis.LiveSpeech), each
        as soon as it is known: the same messages, in the same order."""
        yield from self._spoken(live.pieces(), live.words)

    def _spoken(self, pieces, words):
        """Audio chunks of AUDIO_CHUNK_S and, after each, the frames of the phones that start
        before its end. ``pieces``: (rate, int16 samples, final phones) as they come; a
        chunk goes once a known phone starts at or after its end (no later phone can start
        before it), or once the line is over."""
        import numpy as np

        stream = self.stream
        phones: list = []
        k = at = 0
        held = np.zeros(0, dtype="<i2")
        rate = step = 1
        for rate, samples, new in pieces:
            step = max(int(rate * AUDIO_CHUNK_S), 1)
            phones.extend(new)
            held = np.concatenate((held, samples)) if len(held) else samples
            while len(held) >= step and phones and phones[-1].start >= (at + step) / rate:
                k = yield from self._chunk(held[:step], at, rate, phones, k, words)
                held, at = held[step:], at + step
        for offset in range(0, len(held), step):
            k = yield from self._chunk(held[offset:offset + step], at + offset, rate, phones, k,
                                       words)
        if k < len(phones):
            yield from self._frames(stream.push_utterance_phones(phones[k:], words))
        yield from self._end()

    def _chunk(self, piece, at: int, rate: int, phones: list, k: int, words):
        """One audio message, then the frames of phones[k:] that start before its end;
        returns the index of the first phone not pushed."""
        yield {"type": "audio", "rate": rate, "start": at / rate, "samples": len(piece),
               "encoding": "pcm_s16le", "data": base64.b64encode(piece.tobytes()).decode()}
        until = (at + len(piece)) / rate
        j = k
        while j < len(phones) and phones[j].start < until:
            j += 1
        if j > k:
            yield from self._frames(self.stream.push_utterance_phones(phones[k:j], words))
        return j


def _listening_error(kind: str) -> dict:
    return {"type": "error", "field": "type", "message": f"{kind} while live audio is open: "
            "send end or reset first"}


def _text_field(exc: DivisemeError) -> str:
    """The field of a text message that an error of its speaking concerns."""
    field = getattr(exc, "field", None)
    if field:
        return field
    if exc.message.startswith("--rate"):
        return "rate"
    if exc.message.startswith("unknown voice"):
        return "voice"
    return "text"
