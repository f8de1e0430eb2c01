"""`diviseme serve`: a real WebSocket server on a free loopback port, real clients."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from websockets.sync.client import connect

from diviseme.pipeline.settings import LivingHead, ShotSettings, Source
from diviseme.pipeline.shot import make_tracks
from diviseme.readers import read_utterance
from diviseme.stream import offline_frames
from diviseme.stream.server import StreamServer

REPO = Path(__file__).resolve().parent.parent
LINE = REPO / "sample_stages" / "shots" / "all-visemes" / "input.json"
SETTINGS = ShotSettings(source=Source(kind="text"), fps=30, living_head=LivingHead(seed=5))


@pytest.fixture(scope="module")
def server():
    srv = StreamServer(SETTINGS, "127.0.0.1", 0, max_ahead_s=None)
    port = srv.start()
    yield srv, f"ws://127.0.0.1:{port}"
    srv.stop()


def _phones(u) -> list[dict]:
    return [{"phone": p.symbol, "start": p.start, "end": p.end,
             **({"stress": p.stress} if p.stress is not None else {}),
             **({"word": u.words[p.word], "word_index": p.word} if p.word is not None else {})}
            for p in u.phones]


def _until(ws, kind: str) -> list[dict]:
    out = []
    while True:
        m = json.loads(ws.recv(timeout=30))
        out.append(m)
        if m["type"] == kind:
            return out


def test_when_a_server_warms_up_then_it_has_spoken_a_whole_line_and_frozen_its_heap():
    import gc

    srv = StreamServer(SETTINGS, "127.0.0.1", 0)
    frozen = gc.get_freeze_count()
    try:
        frames = srv.warm_up()
        # "Thank you, that will be all." lasts well over a second at 30 fps
        assert frames > 30
        assert gc.get_freeze_count() > frozen
    finally:
        gc.unfreeze()


def test_when_a_client_streams_phonemes_then_it_gets_the_offline_frames(server):
    _, url = server
    u = read_utterance(LINE)
    phones = _phones(u)
    with connect(url) as ws:
        ready = json.loads(ws.recv(timeout=30))
        assert ready["type"] == "ready" and ready["fps"] == "30/1"
        for i in range(0, len(phones), 4):
            ws.send(json.dumps({"type": "phonemes", "phones": phones[i:i + 4]}))
        ws.send('{"type": "end"}')
        got = _until(ws, "end")
    frames = [m for m in got if m["type"] == "frame"]
    assert frames == [f.to_message() for f in offline_frames(make_tracks(SETTINGS, u))]


def test_when_clients_send_bad_input_or_leave_then_the_others_are_still_served(server):
    srv, url = server
    u = read_utterance(LINE)
    phones = _phones(u)
    with connect(url) as good, connect(url) as bad:
        good.recv(timeout=30), bad.recv(timeout=30)
        good.send(json.dumps({"type": "phonemes", "phones": phones[:5]}))
        bad.send("{not json")
        assert json.loads(bad.recv(timeout=30))["field"] is None
        bad.send(json.dumps({"type": "phonemes",
                             "phones": [{"phone": "m", "start": 0, "end": 0.2},
                                        {"phone": "ZZ", "start": 0.2, "end": 0.3}]}))
        errors = [m for m in _until(bad, "error")]
        assert errors[-1]["field"] == "phones[1].phone"
        bad.send(b"\x00\x01")
        assert "before listen" in json.loads(bad.recv(timeout=30))["message"]
        bad.send(json.dumps({"type": "phonemes", "phones": [{"phone": "A:", "start": 0.3,
                                                              "end": 0.5}]}))
        bad.close()  # mid-utterance
        good.send(json.dumps({"type": "phonemes", "phones": phones[5:]}))
        good.send('{"type": "end"}')
        got = _until(good, "end")
    frames = [m for m in got if m["type"] == "frame"]
    assert frames == [f.to_message() for f in offline_frames(make_tracks(SETTINGS, u))]
    for _ in range(100):
        if srv.clients == 0:
            break
        time.sleep(0.05)
    assert srv.clients == 0


def test_when_a_client_sends_text_then_audio_and_frames_come_back(server):
    _, url = server
    with connect(url) as ws:
        ws.recv(timeout=30)
        ws.send(json.dumps({"type": "text", "text": "The mute muffled the high tones of the "
                                                     "horn, and the tin cans were absent."}))
        got = _until(ws, "end")
    kinds = [m["type"] for m in got]
    assert kinds.count("audio") >= 5 and kinds.count("frame") >= 20
    last_audio = len(kinds) - 1 - kinds[::-1].index("audio")
    assert kinds.index("frame") < last_audio  # frames come while the audio is still coming


@pytest.fixture(scope="module")
def paragraph(shared_data) -> str:
    """Harvard sentence list 30 read twice: about 50 s of speech."""
    text = " ".join((shared_data / "audio" / "harvard-sentences-list30.txt").read_text().split())
    return f"{text} {text}"


def test_when_a_client_sends_a_long_text_then_its_audio_comes_while_espeak_speaks_and_others_are_served(  # noqa: E501
        server, paragraph):
    from diviseme.speech import espeak
    from diviseme.speech.synthesis import speak

    _, url = server
    u = read_utterance(LINE)
    with connect(url) as talker, connect(url) as other:
        talker.recv(timeout=30)
        other.recv(timeout=30)
        talker.send(json.dumps({"type": "text", "text": paragraph}))
        first = json.loads(talker.recv(timeout=30))
        # the server is in this process: its synthesis is still under way
        assert first["type"] == "audio" and first["start"] == 0
        assert espeak.synthesis_progress() is not None
        other.send(json.dumps({"type": "phonemes", "phones": _phones(u)}))
        other.send(json.dumps({"type": "end"}))
        served = _until(other, "end")
        got = [first, *_until(talker, "end")]
    frames = [m for m in served if m["type"] == "frame"]
    assert frames == [f.to_message() for f in offline_frames(make_tracks(SETTINGS, u))]
    spoken = speak(paragraph, source="text message").utterance
    frames = [m for m in got if m["type"] == "frame"]
    assert frames == [f.to_message() for f in offline_frames(make_tracks(SETTINGS, spoken))]
    assert sum(m["samples"] for m in got if m["type"] == "audio") > 40 * 22050


def test_when_a_client_leaves_mid_line_then_its_synthesis_stops_and_the_next_text_is_spoken(
        server, paragraph):
    from diviseme.speech import espeak

    srv, url = server
    with connect(url) as leaver:
        leaver.recv(timeout=30)
        leaver.send(json.dumps({"type": "text", "text": paragraph}))
        assert json.loads(leaver.recv(timeout=30))["type"] == "audio"
    for _ in range(200):  # waits for the server to notice, not for a time
        if espeak.synthesis_progress() is None and srv.clients == 0:
            break
        time.sleep(0.05)
    assert espeak.synthesis_progress() is None and srv.clients == 0
    with connect(url) as ws:
        ws.recv(timeout=30)
        ws.send(json.dumps({"type": "text", "text": "Hello, world."}))
        got = _until(ws, "end")
    assert [m["type"] for m in got].count("audio") >= 5


def test_when_diviseme_serve_runs_then_it_answers_on_its_port_and_stops_on_ctrl_c():
    # started with SIGINT ignored, as from a background shell: serve sets its own handler
    proc = subprocess.Popen([sys.executable, "-m", "diviseme", "serve", "--port", "0",
                             "--no-motion"], stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    try:
        line = proc.stderr.readline()
        assert "serving diviseme.StreamProtocol.1 on ws://127.0.0.1:" in line, line
        port = int(line.split("ws://127.0.0.1:")[1].split()[0])
        with connect(f"ws://127.0.0.1:{port}") as ws:
            assert json.loads(ws.recv(timeout=30))["method"] == "diviseme"
            ws.send(json.dumps({"type": "phonemes", "phones": [
                {"phone": "m", "start": 0.0, "end": 0.1}, {"phone": "A:", "start": 0.1,
                                                          "end": 0.4}]}))
            ws.send('{"type": "end"}')
            assert _until(ws, "end")[-1]["last_frame"] == 1011  # 0.4 s at 24 fps: frames 0..10
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=30) == 130
        assert proc.stderr.read().splitlines()[-1] == (
            f"diviseme serve: interrupted by SIGINT while serving ws://127.0.0.1:{port}; "
            "no file is left half-written")
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def _children(pid: int) -> list[int]:
    out = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        out += [int(c) for c in (task / "children").read_text().split()]
    return out


def _two_workers():
    """`diviseme serve --workers 2` started: (process, port, the workers' pids)."""
    proc = subprocess.Popen([sys.executable, "-m", "diviseme", "serve", "--port", "0",
                             "--workers", "2", "--no-motion"], stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stderr.readline()
        assert "2 workers" in line, line
        return proc, int(line.split("ws://127.0.0.1:")[1].split()[0]), _children(proc.pid)
    except BaseException:
        proc.kill()
        proc.wait()
        raise


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs Linux's /proc")
def test_when_serve_with_workers_is_terminated_then_no_worker_is_left():
    proc, port, workers = _two_workers()
    try:
        assert len(workers) == 2
        for _ in range(4):  # connections spread over the workers; each answers
            with connect(f"ws://127.0.0.1:{port}") as ws:
                assert json.loads(ws.recv(timeout=30))["type"] == "ready"
        proc.terminate()
        assert proc.wait(timeout=30) == 143
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    for _ in range(100):
        if not any(Path(f"/proc/{w}").exists() for w in workers):
            break
        time.sleep(0.1)
    assert not any(Path(f"/proc/{w}").exists() for w in workers)


def _served_by(pid: int, port: int) -> int:
    """The established TCP connections to ``port`` whose socket process ``pid`` holds."""
    inodes = set()
    for path in ("/proc/net/tcp", "/proc/net/tcp6"):
        if not Path(path).exists():
            continue
        for row in Path(path).read_text().splitlines()[1:]:
            fields = row.split()
            if int(fields[1].rsplit(":", 1)[1], 16) == port and fields[3] == "01":
                inodes.add(fields[9])
    held = 0
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        try:
            target = fd.readlink().name
        except OSError:
            continue
        if target.startswith("socket:[") and target[8:-1] in inodes:
            held += 1
    return held


@pytest.mark.skipif(not Path("/proc/net/tcp").exists(), reason="needs Linux's /proc")
def test_serve_hands_each_connection_to_the_worker_with_the_fewest_open():
    import contextlib

    proc, port, workers = _two_workers()
    try:
        with contextlib.ExitStack() as stack:

            def client():
                ws = stack.enter_context(connect(f"ws://127.0.0.1:{port}"))
                assert json.loads(ws.recv(timeout=30))["type"] == "ready"
                return ws

            first = [client() for _ in range(6)]  # held open together: three a worker
            assert sorted(_served_by(w, port) for w in workers) == [3, 3]
            assert _served_by(proc.pid, port) == 0  # the parent only hands them over
            for ws in first[:3]:  # they went to alternate workers: 2 and 1 close
                ws.close()
            for _ in range(100):
                if sum(_served_by(w, port) for w in workers) == 3:
                    break
                time.sleep(0.05)
            for _ in range(3):  # the new ones fill the worker with fewer first
                client()
            assert sorted(_served_by(w, port) for w in workers) == [3, 3]
    finally:
        proc.terminate()
        proc.wait(timeout=30)
