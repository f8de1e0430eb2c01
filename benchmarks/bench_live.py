"""Live audio into `diviseme serve`: 10 concurrent streams of a real recording in real time, latency from sound to its first (provisional) and final weights at 30 fps.

The server runs as its own process (``diviseme serve --port 0 --fps 30``, two workers,
living head on); this process runs 10 WebSocket clients on one asyncio loop, each sending
the Harvard list 30 recording (53.6 s, 16 kHz) as `listen` and then 20 ms binary PCM chunks
at real-time pace, the starts spread over a second. A frame's latency is from the send of
the chunk whose end reaches the frame's time (the moment that sound has reached the server's
client, up to 20 ms after it was spoken) to the arrival of the frame's first message
(provisional, from ``listen`` with ``provisional: true``) and of its final one. Each client's
final frames are checked equal to offline audio-only sync's decoding in blocks
(recognition.json ``decoding: blocks``), and each provisional frame is compared with the
final frame for its time (mean and largest absolute weight difference; also for the first
provisional frame of each time, the one a head following the newest frame shows).
BENCH_LIVE_PROVISIONAL=0 asks for final frames only; BENCH_LIVE_CLIENTS and BENCH_LIVE_WORKERS
set the streams and the server's workers (10 and 2). Bounded: it stops by itself after the
recording, or after 180 s.
"""

from __future__ import annotations

import asyncio
import json
import math
import os
import random
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from process_figures import environment  # noqa: E402

CLIENTS = int(os.environ.get("BENCH_LIVE_CLIENTS", "10"))
FPS = 30
CHUNK_S = 0.02
PROVISIONAL = os.environ.get("BENCH_LIVE_PROVISIONAL", "1") != "0"
WORKERS = os.environ.get("BENCH_LIVE_WORKERS", "2")
TAKE = Path(__file__).resolve().parents[2] / "shared" / "data" / "audio" / \
    "harvard-sentences-list30.16k.wav"
TIMEOUT_S = 180.0


def _offline(pcm_audio):
    """Offline audio-only sync's frames for the take, decoding in blocks."""
    from diviseme.pipeline.settings import ShotSettings, Source
    from diviseme.pipeline.shot import make_tracks
    from diviseme.speech import recognition
    from diviseme.stream import offline_frames

    p = recognition.parameters()
    before, p["decoding"] = p["decoding"], "blocks"
    try:
        utterance = recognition.recognise(pcm_audio).utterance
    finally:
        p["decoding"] = before
    settings = ShotSettings(source=Source(kind="text"), fps=FPS)
    return [f.to_message() for f in offline_frames(make_tracks(settings, utterance))]


def _lookahead(pcm: bytes, provisional: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """The latency the method itself sets, whatever the CPU: for each frame, the audio heard
    (to the end of the chunk that made it final, or that brought its first provisional
    frame) less the frame's time; in speech, all."""
    from diviseme.pipeline.settings import ShotSettings, Source
    from diviseme.stream.protocol import Session

    session = Session(ShotSettings(source=Source(kind="text"), fps=FPS))
    session.handle({"type": "listen", "rate": 16000, "provisional": provisional})
    step = int(16000 * CHUNK_S) * 2
    waits, voiced, seen = [], [], set()
    for i in range(0, len(pcm), step):
        heard = min(i + step, len(pcm)) / 2 / 16000
        for m in session.pcm(pcm[i:i + step]):
            if m["type"] == "frame" and m["frame"] not in seen and \
                    bool(m.get("provisional")) == provisional:
                seen.add(m["frame"])
                waits.append(heard - m["time"])
                voiced.append(m["phoneme"] is not None)
    waits, voiced = np.array(waits) * 1e3, np.array(voiced)
    return waits, waits[voiced]


async def _client(url: str, pcm: bytes, delay: float, out: dict) -> None:
    from websockets.exceptions import ConnectionClosed

    try:
        await _stream(url, pcm, delay, out)
    except ConnectionClosed as exc:  # the server fell so far behind that its keepalive gave up
        out["dropped"].append(str(exc))


async def _stream(url: str, pcm: bytes, delay: float, out: dict) -> None:
    from websockets.asyncio.client import connect

    step = int(16000 * CHUNK_S) * 2
    chunks = [pcm[i:i + step] for i in range(0, len(pcm), step)]
    sent = [0.0] * len(chunks)
    latencies, frames, first = [], [], []
    waiting: dict[int, list] = {}  # frame -> provisional weights not yet met by the final
    out["latencies"].append(latencies)  # filled as the frames come, kept if the client drops
    out["first"].append(first)
    async with connect(url, max_size=1 << 22, compression=None, ping_interval=None) as ws:
        json.loads(await ws.recv())  # ready

        async def receive():
            async for raw in ws:
                now = time.perf_counter()
                m = json.loads(raw)
                if m["type"] == "frame":
                    # the chunk whose end reaches the frame's time
                    k = min(max(math.ceil(m["time"] / CHUNK_S - 1e-9) - 1, 0), len(chunks) - 1)
                    if not sent[k]:  # a frame before its sound was sent cannot be: an error
                        out["errors"].append({"frame": m["frame"], "early": True})
                        continue
                    lag = (now - sent[k], m["phoneme"] is not None)
                    if m.get("provisional"):
                        if m["frame"] not in waiting:
                            waiting[m["frame"]] = []
                            first.append(lag)
                        waiting[m["frame"]].append(m["weights"])
                        continue
                    latencies.append(lag)
                    if m["frame"] not in waiting and PROVISIONAL:
                        first.append(lag)  # no provisional frame came before the final
                    _compare(waiting.pop(m["frame"], []), m["weights"], out["differences"])
                    frames.append(m)
                elif m["type"] == "end":
                    return
                elif m["type"] == "error":
                    out["errors"].append(m)

        listener = asyncio.create_task(receive())
        await asyncio.sleep(delay)
        await ws.send(json.dumps({"type": "listen", "rate": 16000,
                                  "provisional": PROVISIONAL}))
        t0 = time.perf_counter()
        for k, chunk in enumerate(chunks):
            wait = t0 + (k + 1) * CHUNK_S - time.perf_counter()  # a chunk goes once spoken
            if wait > 0:
                await asyncio.sleep(wait)
            sent[k] = time.perf_counter()
            await ws.send(chunk)
        await ws.send('{"type": "end"}')
        await listener
    out["streams"].append(frames)


def _compare(provisional: list[dict], final: dict, into: dict) -> None:
    """Absolute weight differences of a frame's provisional messages from its final one:
    all of them, and the first (sent soonest, shown when the frame's time comes)."""
    names = list(final)
    target = np.array([final[n] for n in names])
    for i, weights in enumerate(provisional):
        d = np.abs(np.array([weights.get(n, 0.0) for n in names]) - target)
        into["all"].append((float(d.mean()), float(d.max())))
        if i == 0:
            into["first"].append((float(d.mean()), float(d.max())))


async def _load(url: str, pcm: bytes) -> dict:
    rng = random.Random(7)
    out = {"latencies": [], "first": [], "streams": [], "errors": [], "dropped": [],
           "differences": {"all": [], "first": []}}
    tasks = [_client(url, pcm, rng.uniform(0.0, 1.0), out) for _ in range(CLIENTS)]
    await asyncio.wait_for(asyncio.gather(*tasks), TIMEOUT_S)
    return out


def _server_cpu_s(pid: int) -> float:
    """CPU seconds (user + system) of the server and its worker processes, from /proc."""
    tick = os.sysconf("SC_CLK_TCK")
    total = 0.0
    pids = [pid]
    try:
        pids += [int(c) for c in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    except OSError:
        pass
    for p in pids:
        try:
            fields = Path(f"/proc/{p}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        total += (int(fields[11]) + int(fields[12])) / tick
    return total


def main() -> dict:
    if not TAKE.is_file():
        print(f"live: skipped, {TAKE} not found")
        return {}
    from diviseme.speech.audio import read_audio

    audio = read_audio(TAKE)
    pcm = audio.mono().resampled(16000).int16()
    expected = _offline(audio)
    ahead, ahead_speech = _lookahead(pcm)
    first_ahead = _lookahead(pcm, True)[0] if PROVISIONAL else ahead
    proc = subprocess.Popen([sys.executable, "-m", "diviseme", "serve", "--port", "0",
                             "--fps", str(FPS), "--workers", WORKERS], stderr=subprocess.PIPE, text=True,
                            env=environment())
    try:
        line = proc.stderr.readline()
        port = int(line.split("ws://127.0.0.1:")[1].split()[0])
        load0 = os.getloadavg()[0]
        cpu0 = _server_cpu_s(proc.pid)
        t0, c0 = time.perf_counter(), time.process_time()
        got = asyncio.run(_load(f"ws://127.0.0.1:{port}", pcm))
        wall, clients_cpu = time.perf_counter() - t0, time.process_time() - c0
        cpu = _server_cpu_s(proc.pid) - cpu0
        load1 = os.getloadavg()[0]
    finally:
        proc.terminate()
        proc.wait(timeout=30)
    every = [x for client in got["latencies"] for x in client]
    lat = np.array([t for t, _ in every]) * 1e3
    speech = np.array([t for t, voiced in every if voiced]) * 1e3
    differing = [sum(1 for a, b in zip(f, expected) if a != b) + abs(len(f) - len(expected))
                 for f in got["streams"]]
    worst = max((abs(a["weights"][k] - b["weights"][k]) for f in got["streams"]
                 for a, b in zip(f, expected) for k in b["weights"]), default=0.0)
    r = {"clients": CLIENTS, "fps": FPS, "take_s": round(audio.duration, 2),
         "frames_per_client": len(expected),
         "clients_equal_to_offline": sum(1 for f in got["streams"] if f == expected),
         "frames_differing_max": max(differing, default=0),
         "weight_difference_max": round(float(worst), 4),
         "errors": len(got["errors"]), "dropped": len(got["dropped"]),
         "wall_s": round(wall, 1),
         "server_cpu_s": round(cpu, 1), "server_cores_busy": round(cpu / wall, 2),
         "clients_cpu_s": round(clients_cpu, 1),
         "load_average_before": round(load0, 2), "load_average_after": round(load1, 2),
         "latency_ms_p50": round(float(np.percentile(lat, 50)), 1),
         "latency_ms_p99": round(float(np.percentile(lat, 99)), 1),
         "latency_ms_max": round(float(lat.max()), 1),
         "speech_latency_ms_p50": round(float(np.percentile(speech, 50)), 1),
         "speech_latency_ms_p99": round(float(np.percentile(speech, 99)), 1),
         "method_wait_ms_p50": round(float(np.percentile(ahead, 50)), 1),
         "method_wait_ms_p99": round(float(np.percentile(ahead, 99)), 1),
         "method_wait_speech_ms_p50": round(float(np.percentile(ahead_speech, 50)), 1),
         "method_wait_speech_ms_p99": round(float(np.percentile(ahead_speech, 99)), 1),
         "provisional": PROVISIONAL}
    if PROVISIONAL:
        firsts = np.array([t for client in got["first"] for t, _ in client]) * 1e3
        diffs = got["differences"]
        r.update({
            "first_latency_ms_p50": round(float(np.percentile(firsts, 50)), 1),
            "first_latency_ms_p99": round(float(np.percentile(firsts, 99)), 1),
            "first_latency_ms_max": round(float(firsts.max()), 1),
            "method_first_wait_ms_p50": round(float(np.percentile(first_ahead, 50)), 1),
            "method_first_wait_ms_p99": round(float(np.percentile(first_ahead, 99)), 1),
            "provisional_frames": len(diffs["all"]),
            "provisional_mean_abs_difference": round(float(np.mean([a for a, _ in diffs["all"]])), 4),
            "provisional_max_abs_difference": round(max(b for _, b in diffs["all"]), 4),
            "first_provisional_mean_abs_difference":
                round(float(np.mean([a for a, _ in diffs["first"]])), 4),
            "first_provisional_p99_max_abs_difference":
                round(float(np.percentile([b for _, b in diffs["first"]], 99)), 4)})
    print(f"{CLIENTS} streams of {r['take_s']} s at {FPS} fps in 20 ms chunks, real time: "
          f"{r['clients_equal_to_offline']} gave offline sync's {len(expected)} frames exactly "
          f"(decoding in blocks); at most {r['frames_differing_max']} frames differ, by at most "
          f"{r['weight_difference_max']:g} in a weight; {r['errors']} errors, {r['dropped']} "
          f"connections dropped; the server used "
          f"{r['server_cpu_s']:.1f} CPU s ({r['server_cores_busy']:.2f} cores busy), the "
          f"clients on the same machine {r['clients_cpu_s']:.1f} CPU s; load "
          f"average {load0:.2f} before, {load1:.2f} after")
    print(f"sound to weights: p50 {r['latency_ms_p50']:.0f} ms, p99 {r['latency_ms_p99']:.0f} ms, "
          f"max {r['latency_ms_max']:.0f} ms: "
          f"{'meets' if r['latency_ms_p99'] <= 150 else 'misses'} p99 <= 150 ms; frames in "
          f"speech (not in a pause) p50 {r['speech_latency_ms_p50']:.0f} ms, p99 "
          f"{r['speech_latency_ms_p99']:.0f} ms")
    print(f"what the method waits for (audio heard beyond a frame when it is final, no CPU "
          f"time): p50 {r['method_wait_ms_p50']:.0f} ms, p99 {r['method_wait_ms_p99']:.0f} ms; "
          f"in speech p50 {r['method_wait_speech_ms_p50']:.0f} ms, p99 "
          f"{r['method_wait_speech_ms_p99']:.0f} ms")
    if PROVISIONAL:
        print(f"sound to first (provisional) weights: p50 {r['first_latency_ms_p50']:.0f} ms, "
              f"p99 {r['first_latency_ms_p99']:.0f} ms, max {r['first_latency_ms_max']:.0f} ms: "
              f"{'meets' if r['first_latency_ms_p99'] <= 150 else 'misses'} p99 <= 150 ms; "
              f"the method's wait for them p50 {r['method_first_wait_ms_p50']:.0f} ms, p99 "
              f"{r['method_first_wait_ms_p99']:.0f} ms")
        print(f"provisional against final ({r['provisional_frames']} provisional frames): mean "
              f"absolute weight difference {r['provisional_mean_abs_difference']:.4f}, largest "
              f"{r['provisional_max_abs_difference']:.3f}; the first of each frame: mean "
              f"{r['first_provisional_mean_abs_difference']:.4f}, p99 of its largest "
              f"{r['first_provisional_p99_max_abs_difference']:.3f}")
    return r


if __name__ == "__main__":
    main()
