"""`diviseme serve` under load: 50 concurrent clients on loopback at 30 fps, frame delivery time.

The server runs as its own process (``diviseme serve --port 0 --fps 30``, living head on);
this process runs 50 WebSocket clients on one asyncio loop. Each streams the 26.7 s MFA
corpus alignment of the shared data in real time, one phone a message sent when the phone
has ended (as an aligner or a speech engine gives them), the clients' starts spread over a
second. A frame's delivery time is from the send of the message that made it final (known
from a local Stream fed the same way) to its arrival. Target: p99 at most 50 ms. The test
is bounded: it stops by itself after the line (about 30 s), or after 120 s whatever happens.
"""

from __future__ import annotations

import asyncio
import json
import random
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

CLIENTS = 50
FPS = 30
CORPUS = Path(__file__).resolve().parents[2] / "shared" / "data" / "alignments" / "mfa" / \
    "acoustic_corpus.TextGrid"
TIMEOUT_S = 120.0


def _messages():
    """The line as one phonemes message a phone, and which message makes each frame final."""
    from diviseme.pipeline.settings import ShotSettings, Source
    from diviseme.readers import read_utterance
    from diviseme.stream import Stream

    u = read_utterance(CORPUS)
    stream = Stream(ShotSettings(source=Source(kind="text"), fps=FPS))
    messages, owner = [], []
    for k, p in enumerate(u.phones):
        item = {"phone": p.symbol, "start": p.start, "end": p.end}
        if p.stress is not None:
            item["stress"] = p.stress
        if p.word is not None:
            item["word"], item["word_index"] = u.words[p.word], p.word
        messages.append((p.end, json.dumps({"type": "phonemes", "phones": [item]})))
        owner += [k] * len(stream.push_utterance_phones([p], u.words))
    owner += [len(messages)] * len(stream.end())  # made final by the end message
    return messages, owner


async def _client(url: str, messages, owner, delay: float, out: dict) -> None:
    from websockets.asyncio.client import connect

    sent = [0.0] * (len(messages) + 1)
    latencies = []
    async with connect(url, max_size=1 << 22, compression=None) as ws:
        json.loads(await ws.recv())  # ready

        async def receive():
            frames = 0
            async for raw in ws:
                now = time.perf_counter()
                m = json.loads(raw)
                if m["type"] == "frame":
                    latencies.append(now - sent[owner[frames]])
                    frames += 1
                elif m["type"] == "end":
                    return frames
                elif m["type"] == "error":
                    out["errors"].append(m)
            return frames

        listener = asyncio.create_task(receive())
        await asyncio.sleep(delay)
        t0 = time.perf_counter()
        for k, (end, text) in enumerate(messages):
            wait = t0 + end - time.perf_counter()
            if wait > 0:
                await asyncio.sleep(wait)
            sent[k] = time.perf_counter()
            await ws.send(text)
        sent[len(messages)] = time.perf_counter()
        await ws.send('{"type": "end"}')
        frames = await listener
    out["latencies"] += latencies
    out["frames"].append(frames)


async def _load(url: str, messages, owner) -> dict:
    rng = random.Random(7)
    out = {"latencies": [], "frames": [], "errors": []}
    tasks = [_client(url, messages, owner, rng.uniform(0.0, 1.0), out) for _ in range(CLIENTS)]
    await asyncio.wait_for(asyncio.gather(*tasks), TIMEOUT_S)
    return out


def main() -> dict:
    if not CORPUS.is_file():
        print(f"serve: skipped, {CORPUS} not found")
        return {}
    messages, owner = _messages()
    proc = subprocess.Popen([sys.executable, "-m", "diviseme", "serve", "--port", "0",
                             "--fps", str(FPS), "--workers", "2"], stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stderr.readline()
        port = int(line.split("ws://127.0.0.1:")[1].split()[0])
        t0 = time.perf_counter()
        got = asyncio.run(_load(f"ws://127.0.0.1:{port}", messages, owner))
        wall = time.perf_counter() - t0
    finally:
        proc.terminate()
        proc.wait(timeout=30)
    lat = np.array(got["latencies"]) * 1e3
    expected = len(owner)
    r = {"clients": CLIENTS, "fps": FPS, "frames_per_client": expected,
         "clients_with_every_frame": sum(1 for f in got["frames"] if f == expected),
         "errors": len(got["errors"]), "wall_s": round(wall, 1),
         "delivery_ms_p50": round(float(np.percentile(lat, 50)), 2),
         "delivery_ms_p99": round(float(np.percentile(lat, 99)), 2),
         "delivery_ms_max": round(float(lat.max()), 2)}
    print(f"{CLIENTS} clients at {FPS} fps, {expected} frames each, {r['wall_s']} s: "
          f"{r['clients_with_every_frame']} got every frame, {r['errors']} errors")
    print(f"frame delivery: p50 {r['delivery_ms_p50']:.1f} ms, p99 {r['delivery_ms_p99']:.1f} ms, "
          f"max {r['delivery_ms_max']:.1f} ms: "
          f"{'meets' if r['delivery_ms_p99'] <= 50 else 'misses'} p99 <= 50 ms")
    return r


if __name__ == "__main__":
    main()
