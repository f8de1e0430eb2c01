"""Live audio in: 16 kHz PCM over the stream protocol, recognised as it comes, gives the frames
of offline audio-only sync decoding the same take in blocks; malformed audio gets one error
and the session goes on."""

from __future__ import annotations

import base64
import json
import time
from fractions import Fraction

import pytest
from websockets.sync.client import connect

from diviseme.pipeline.settings import LivingHead, ShotSettings, Source
from diviseme.pipeline.shot import make_tracks
from diviseme.speech import recognition
from diviseme.speech.audio import read_audio
from diviseme.stream import offline_frames
from diviseme.stream.audio_in import AudioIn
from diviseme.stream.protocol import PROVISIONAL_EVERY, Session
from diviseme.stream.server import StreamServer

SETTINGS = ShotSettings(source=Source(kind="text"), fps=Fraction(30),
                        living_head=LivingHead(seed=3))
CHUNK = 640  # 20 ms of 16 kHz 16-bit PCM


@pytest.fixture()
def blocks():
    """Offline audio-only sync decoding as a stream does (recognition.json decoding: blocks)."""
    p = recognition.parameters()
    before = p["decoding"]
    p["decoding"] = "blocks"
    yield
    p["decoding"] = before


def _pcm(shared_data, name: str) -> tuple[object, bytes]:
    audio = read_audio(shared_data / "audio" / name)
    return audio, audio.mono().resampled(16000).int16()


def _streamed_phones(pcm: bytes) -> list[tuple]:
    live = AudioIn()
    out = []
    for i in range(0, len(pcm), CHUNK):
        out += live.feed(pcm[i:i + CHUNK])
    out += live.finish()
    return [(m["phone"], m["start"], m["end"], m.get("stress")) for m in out]


def _offline_phones(audio) -> list[tuple]:
    return [(p.symbol, p.start, p.end, p.stress) for p in recognition.recognise(audio).utterance.phones]


def test_when_arctic_is_streamed_in_20_ms_chunks_then_its_phones_are_offline_sync_s(shared_data, blocks):
    audio, pcm = _pcm(shared_data, "arctic_a0009.wav")
    streamed = _streamed_phones(pcm)
    offline = _offline_phones(audio)
    assert len(streamed) == 36
    assert [(s, pytest.approx(a, abs=1e-9), pytest.approx(b, abs=1e-9), t)
            for s, a, b, t in offline] == streamed
    # the phones do not depend on the chunks the audio came in
    assert _streamed_phones_in(pcm, 2 * 1601) == streamed


def _streamed_phones_in(pcm: bytes, size: int) -> list[tuple]:
    live = AudioIn()
    out = []
    for i in range(0, len(pcm), size):
        out += live.feed(pcm[i:i + size])
    out += live.finish()
    return [(m["phone"], m["start"], m["end"], m.get("stress")) for m in out]


def test_when_harvard_is_streamed_then_its_phones_match_offline_but_a_closure_edge(shared_data, blocks):
    """The one difference over 53.6 s: a stop's closure start, whose silence threshold a stream
    takes from the speech heard so far (offline: the whole take), 10 ms off."""
    audio, pcm = _pcm(shared_data, "harvard-sentences-list30.16k.wav")
    streamed = _streamed_phones(pcm)
    offline = _offline_phones(audio)
    assert len(streamed) == len(offline) == 319
    assert [s[0] for s in streamed] == [o[0] for o in offline]
    moved = [(s, o) for s, o in zip(streamed, offline)
             if abs(s[1] - o[1]) > 1e-9 or abs(s[2] - o[2]) > 1e-9]
    assert len(moved) == 2  # the phone before the stop ends where the stop starts
    assert all(abs(s[1] - o[1]) <= 0.0100001 and abs(s[2] - o[2]) <= 0.0100001 for s, o in moved)


@pytest.fixture(scope="module")
def server():
    srv = StreamServer(SETTINGS, "127.0.0.1", 0)  # --max-ahead 5: audio is sent in real time
    port = srv.start()
    yield f"ws://127.0.0.1:{port}"
    srv.stop()


def _until(ws, kind: str) -> list[dict]:
    out = []
    while True:
        m = json.loads(ws.recv(timeout=30))
        out.append(m)
        if m["type"] == kind:
            return out


def _streamed_in_real_time(server, pcm: bytes, listen: dict) -> list[dict]:
    """What the server answers to ``listen``, then ``pcm`` in 20 ms chunks at real-time pace,
    then ``end``, up to its ``end`` (the ``ready`` after it checked)."""
    with connect(server) as ws:
        assert json.loads(ws.recv(timeout=30))["type"] == "ready"
        ws.send(json.dumps(listen))
        t0 = time.monotonic()
        for k, i in enumerate(range(0, len(pcm), CHUNK)):
            time.sleep(max(t0 + k * 0.02 - time.monotonic(), 0.0))
            ws.send(pcm[i:i + CHUNK])
        ws.send('{"type": "end"}')
        got = _until(ws, "end")
        assert json.loads(ws.recv(timeout=30))["type"] == "ready"
    return got


def test_when_arctic_is_streamed_over_a_websocket_in_real_time_then_the_weights_are_offline_sync_s(
        shared_data, server, blocks):
    audio, pcm = _pcm(shared_data, "arctic_a0009.wav")
    got = _streamed_in_real_time(server, pcm, {"type": "listen", "rate": 16000,
                                               "encoding": "pcm_s16le"})
    frames = [m for m in got if m["type"] == "frame"]
    assert [m["type"] for m in got if m["type"] != "frame"] == ["end"]
    expected = [f.to_message() for f in offline_frames(
        make_tracks(SETTINGS, recognition.recognise(audio).utterance))]
    assert len(frames) == 94  # 3.095 s at 30 fps
    assert frames == expected


def test_when_a_client_sends_malformed_audio_then_it_gets_one_error_and_the_session_goes_on(
        shared_data, server):
    _, pcm = _pcm(shared_data, "arctic_a0009.wav")
    with connect(server) as ws:
        ws.recv(timeout=30)
        ws.send(pcm[:CHUNK])  # before listen
        error = json.loads(ws.recv(timeout=30))
        assert error["type"] == "error" and "before listen" in error["message"]
        ws.send(json.dumps({"type": "listen", "rate": 44100}))
        error = json.loads(ws.recv(timeout=30))
        assert error == {"type": "error", "field": "rate", "message":
                         "44100 Hz is not taken: live audio comes at 16000 Hz (16-bit mono "
                         "little-endian PCM); resample it before sending"}
        ws.send(json.dumps({"type": "listen", "rate": 16000}))
        ws.send(pcm[:CHUNK + 1])  # an odd byte count
        error = json.loads(ws.recv(timeout=30))
        assert error["type"] == "error" and error["message"].startswith("641 bytes is not a whole")
        ws.send(json.dumps({"type": "phonemes", "phones": [{"phone": "m", "start": 0, "end": 1}]}))
        error = json.loads(ws.recv(timeout=30))
        assert error["field"] == "type" and "live audio is open" in error["message"]
        ws.send(pcm[:16000])  # half a second of it, then the end
        ws.send('{"type": "end"}')
        got = _until(ws, "end")
        assert [m["type"] for m in got if m["type"] != "frame"] == ["end"]
        assert got[-1]["frames"] == 16  # 0 to 0.5 s at 30 fps
        assert all(0.0 <= w <= 1.0 for m in got[:-1] for w in m["weights"].values())


def test_when_audio_runs_ahead_of_the_clock_then_the_chunk_is_refused():
    now = [0.0]
    session = Session(SETTINGS, max_ahead_s=1.0, clock=lambda: now[0])
    assert session.handle({"type": "listen", "rate": 16000}) == []
    silence = bytes(2 * 16000)  # one second
    assert session.pcm(silence) == []  # 1 s ahead: within the limit (silence: no phone yet)
    refused = session.pcm(silence)
    assert refused[0]["type"] == "error"
    assert refused[0]["message"].startswith("the audio would reach 2.00 s, 2.00 s ahead of real time")
    assert len(refused) == 1
    now[0] = 1.5
    assert session.pcm(silence) == []  # 2 s at 1.5 s: taken


def test_when_pcm_comes_as_base64_lines_then_bad_base64_is_named(shared_data):
    _, pcm = _pcm(shared_data, "arctic_a0009.wav")
    session = Session(SETTINGS)
    session.handle({"type": "listen", "rate": 16000})
    assert session.handle({"type": "pcm", "data": "@@@"}) == [
        {"type": "error", "field": "data", "message": "not valid base64: give the PCM bytes "
                                                      "base64-encoded"}]
    first = session.handle({"type": "pcm", "data": base64.b64encode(pcm[:32000]).decode()})
    out = first + session.handle({"type": "end"})
    assert [m["type"] for m in out if m["type"] != "frame"] == ["end", "ready"]
    assert out[-2]["frames"] == 31  # 0 to 1 s at 30 fps


def _session_answers(pcm: bytes, listen: dict) -> list[tuple[float, list[dict]]]:
    """(seconds of audio heard, the answer) for each 20 ms chunk of ``pcm``, then for end;
    frames numbered from 0 (SETTINGS' shots start at frame 1001)."""
    session = Session(SETTINGS)
    first = session.ready()["start_frame"]
    assert first == 1001
    assert session.handle(listen) == []
    out = []
    for i in range(0, len(pcm), CHUNK):
        out.append((min(i + CHUNK, len(pcm)) / 32000, session.pcm(pcm[i:i + CHUNK])))
    out.append((len(pcm) / 32000, session.handle({"type": "end"})))
    for _, answer in out:
        for m in answer:
            if m["type"] == "frame":
                m["frame"] -= first
    return out


def test_when_a_client_asks_for_provisional_frames_then_each_chunk_brings_them_up_to_the_audio_heard(
        shared_data, blocks):
    from diviseme.stream.protocol import _validator

    _, pcm = _pcm(shared_data, "arctic_a0009.wav")
    answers = _session_answers(pcm, {"type": "listen", "rate": 16000, "provisional": True})
    final_to = -1  # the last final frame sent
    shown = -1  # the last frame the audio has reached so far, with a provisional frame
    first: dict[int, tuple[bool, float]] = {}  # frame -> (provisional?, audio heard) at first
    for heard, answer in answers[:-1]:
        frames = [m for m in answer if m["type"] == "frame"]
        final = [m["frame"] for m in frames if not m.get("provisional")]
        provisional = [m for m in frames if m.get("provisional")]
        for m in frames:
            _validator("frame").validate(m)
            first.setdefault(m["frame"], (bool(m.get("provisional")), heard))
        # final frames come first in an answer, as without provisional frames
        assert [m["frame"] for m in frames[:len(final)]] == final
        if final:
            assert final == list(range(final_to + 1, final_to + 1 + len(final)))
            final_to = final[-1]
        reached = int(heard * 30 + 1e-9)
        if reached >= shown + PROVISIONAL_EVERY and reached > final_to:
            # a chunk that passes PROVISIONAL_EVERY frames not sent provisionally: up to it,
            # from those after the last final frame that lie within the decoder's lookahead
            # (0.2 s: 6 frames) of the one sent before
            start = max(final_to + 1, shown + 1 - 6)
            assert [m["frame"] for m in provisional] == list(range(start, reached + 1))
            assert all(m["provisional"] is True and m["time"] <= heard + 1e-9
                       for m in provisional)
            shown = reached
        else:
            assert provisional == []
    assert all(not m.get("provisional") for m in answers[-1][1])  # end: final frames only
    end = answers[-1][1][-2]
    assert end["type"] == "end" and end["frames"] == 94
    # every frame the audio reached came first as a provisional frame, within a chunk and
    # PROVISIONAL_EVERY - 1 frames of its sound (the final ones wait for the method's
    # context: up to seconds); the last frames, which the audio passed too few of before
    # its end, come final with end
    reached = [f for f in range(94) if f / 30 <= len(pcm) / 32000]
    assert len(reached) == 93
    early = reached[:len(reached) - (PROVISIONAL_EVERY - 1)]
    assert all(first[f][0] for f in early)
    assert set(reached) - set(early) <= {f for f in reached if f not in first}
    assert max(first[f][1] - f / 30 for f in early) <= 0.02 + (PROVISIONAL_EVERY - 1) / 30 + 1e-9
    # the newest frame is a guess at the phone being spoken, not the mouth going to rest:
    # its first guesses open or shape the mouth as often as the final frames do, about
    firsts = {}
    for _, a in answers[:-1]:
        for m in a:
            if m.get("provisional"):
                firsts.setdefault(m["frame"], m)
    final_peaks = {m["frame"]: max(m["weights"].values()) for _, a in answers for m in a
                   if m["type"] == "frame" and not m.get("provisional")}
    opened = sum(max(m["weights"].values()) > 0.2 for m in firsts.values())
    assert opened >= 0.8 * sum(final_peaks[f] > 0.2 for f in firsts)
    # and they are guesses near the final frames: the mouth moves the same way on average
    finals = {m["frame"]: m["weights"] for _, a in answers for m in a
              if m["type"] == "frame" and not m.get("provisional")}
    diffs = [abs(w - finals[m["frame"]][k]) for _, a in answers for m in a
             if m.get("provisional") for k, w in m["weights"].items()]
    assert 0.0 < sum(diffs) / len(diffs) < 0.05


def test_when_a_client_does_not_ask_for_provisional_frames_then_its_stream_is_the_final_one(
        shared_data, blocks):
    _, pcm = _pcm(shared_data, "arctic_a0009.wav")
    plain = _session_answers(pcm, {"type": "listen", "rate": 16000})
    off = _session_answers(pcm, {"type": "listen", "rate": 16000, "provisional": False})
    asked = _session_answers(pcm, {"type": "listen", "rate": 16000, "provisional": True})
    assert off == plain
    assert not any(m.get("provisional") for _, a in plain for m in a)
    # a client that ignores the provisional frames gets the same messages, chunk by chunk
    assert [[m for m in a if not m.get("provisional")] for _, a in asked] == [a for _, a in plain]
    assert sum(1 for _, a in asked for m in a if m.get("provisional")) > 93


def test_when_arctic_is_streamed_with_provisional_frames_then_final_frames_replace_them_and_equal_offline(
        shared_data, server, blocks):
    audio, pcm = _pcm(shared_data, "arctic_a0009.wav")
    got = _streamed_in_real_time(server, pcm, {"type": "listen", "rate": 16000,
                                               "provisional": True})
    assert [m["type"] for m in got if m["type"] != "frame"] == ["end"]
    final = [m for m in got if m["type"] == "frame" and not m.get("provisional")]
    expected = [f.to_message() for f in offline_frames(
        make_tracks(SETTINGS, recognition.recognise(audio).utterance))]
    assert final == expected and got[-1]["frames"] == 94
    # each frame the audio reached came provisionally before its final frame replaced it
    # (but the last, which the audio passed too few frames beyond before its end)
    order = [(m["frame"] - 1001, bool(m.get("provisional"))) for m in got if m["type"] == "frame"]
    for f in range(93 - (PROVISIONAL_EVERY - 1)):
        assert order.index((f, True)) < order.index((f, False)), f
    # no provisional frame after a frame's final one
    final_at = {f: i for i, (f, p) in enumerate(order) if not p}
    assert all(i < final_at[f] for i, (f, p) in enumerate(order) if p)


def test_when_the_server_answers_chunks_late_then_it_sheds_provisional_frames_until_it_catches_up(
        shared_data):
    from diviseme.stream.protocol import PROVISIONAL_SHED_S

    assert PROVISIONAL_SHED_S == 0.1
    _, pcm = _pcm(shared_data, "arctic_a0009.wav")
    now = [100.0]
    session = Session(SETTINGS, clock=lambda: now[0])
    session.handle({"type": "listen", "rate": 16000, "provisional": True})
    plain = Session(SETTINGS)
    plain.handle({"type": "listen", "rate": 16000})
    with_provisional = []
    for k, i in enumerate(range(0, len(pcm), CHUNK)):
        # real time for 1 s; then the answers fall 0.3 s behind for 0.5 s of audio and
        # catch up again (answered as fast as they come) over the next 0.5 s
        now[0] += 0.02 if k < 50 else 0.02 + 0.3 / 25 if k < 75 else 0.02 - 0.3 / 25 if k < 100 \
            else 0.02
        answer = session.pcm(pcm[i:i + CHUNK])
        final = [m for m in answer if not m.get("provisional")]
        assert final == plain.pcm(pcm[i:i + CHUNK])  # final frames as without provisional
        with_provisional.append(len(final) < len(answer))
    behind = [k for k in range(len(with_provisional)) if 50 <= k < 100
              and (k - 49) * 0.3 / 25 - max(k - 74, 0) * 0.6 / 25 > 0.1 + 1e-9]
    assert behind and not any(with_provisional[k] for k in behind)
    # provisional frames before and after (every PROVISIONAL_EVERY frames: 3 chunks of 5)
    assert sum(with_provisional[:50]) > 25 / PROVISIONAL_EVERY
    assert sum(with_provisional[100:]) > 25 / PROVISIONAL_EVERY
