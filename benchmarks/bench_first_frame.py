"""Time to the first review frame: `diviseme render SHOT --frames 1001` to the EXR on disk.

A fresh process renders the sample shot's first frame at 640x480 with the command's
defaults (the review preset), --runs times with a warm cache (Dr.Jit's kernels and
diviseme's render buffers kept by an earlier run on the machine) and once cold (both
caches empty). The head is measured as the sample stages hold it and as a copy in the
other format made here (.usda for a .usdc head; a shot beside it refers to it). One
more child process times the phases of a warm first frame (imports, stage, variant,
scene, render, denoise, EXR) to say where the time goes.

Usage: python benchmarks/bench_first_frame.py [--runs 5] [--resolution 640x480]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from process_figures import environment  # noqa: E402

REPO = Path(__file__).resolve().parent.parent

#: the phases of a first frame, timed in a child process (printed as JSON)
_PHASES = r"""
import json, sys, time
t0 = time.perf_counter(); marks = {}; since = [t0]
def mark(name):
    now = time.perf_counter(); marks[name] = round(now - since[0], 3); since[0] = now
from pathlib import Path
from diviseme.render import exr
from diviseme.render.frames import FrameRenderer, Settings
from diviseme.render.quality import render_settings
from diviseme.render.scene import open_stage
from diviseme.render.variants import choose
mark("imports")
stage = open_stage(sys.argv[1]); mark("open the stage")
choice = choose(None); mark("choose the variant")
w, h = (int(v) for v in sys.argv[2].split("x"))
r = FrameRenderer(sys.argv[1], Settings(w, h, **render_settings(None, None, None)), choice,
                  stage=stage)
mark("build the scene")
frame = int(r.shot.start)
layers, stats = r.render(frame)
parts = dict(r.seconds, denoise=r.denoise_seconds)
mark("frame")
frame_s = marks.pop("frame")
for name, key in (("pose", "pose"), ("render (Mitsuba, beauty)", "beauty"),
                  ("render (Mitsuba, depth/normal/albedo)", "layers"), ("denoise", "denoise")):
    marks[name] = round(parts[key], 3)
marks["read back, colour space"] = round(frame_s - sum(parts.values()), 3)
from diviseme.render.frames import KernelStats
exr.write_frame(Path(sys.argv[3]), layers, r.metadata(frame, KernelStats(), 0.0))
mark("write the EXR")
marks["total"] = round(time.perf_counter() - t0, 3)
print(json.dumps(marks))
"""


def _shot() -> Path:
    shot = REPO / "sample_stages" / "shots" / "all-visemes" / "shot.usda"
    if not shot.is_file():
        raise SystemExit("bench_first_frame: no sample shot; run 'make samples'")
    return shot


def head_copy(shot: Path, folder: Path) -> tuple[str, str, Path]:
    """The shot with its head in the other format (.usda for a .usdc head, and the other way
    round): the head's layer exported beside a copy of the shot whose reference names it
    (textures copied so the head's paths resolve). Returns (own format, copy's, shot)."""
    from pxr import Sdf

    from diviseme.render.scene import open_stage  # with the bundled head's search path

    stage = open_stage(shot)
    head = next(layer for layer in stage.GetUsedLayers()
                if layer.realPath and Path(layer.realPath).stem == "head")
    own = Path(head.realPath).suffix.lstrip(".")
    other = "usda" if own == "usdc" else "usdc"
    Sdf.Layer.FindOrOpen(head.realPath).Export(str(folder / f"head.{other}"))
    textures = Path(head.realPath).parent / "textures"
    if textures.is_dir():
        shutil.copytree(textures, folder / "textures")
    for name in ("shot.anim.usda", "shot.anim.usdc", "input.json"):
        if (shot.parent / name).exists():
            shutil.copy(shot.parent / name, folder / name)
    text = shot.read_text(encoding="utf-8")
    text = text.replace("@diviseme_sample_head.usda@", f"@./head.{other}@")
    (folder / "shot.usda").write_text(text, encoding="utf-8")
    return own, other, folder / "shot.usda"


def _run(shot: Path, out: Path, env: dict, resolution: str) -> float:
    t = time.perf_counter()
    subprocess.run([sys.executable, "-m", "diviseme", "render", str(shot), "-o", str(out),
                    "--frames", "1001", "--resolution", resolution, "--quiet"],
                   check=True, env=env, capture_output=True)
    seconds = time.perf_counter() - t
    if not list(out.glob("*.1001.exr")):
        raise RuntimeError(f"no EXR written in {out}")
    shutil.rmtree(out)
    return seconds


def _load() -> float:
    return round(os.getloadavg()[0], 2)


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=5, help="warm runs a head format (median)")
    p.add_argument("--resolution", default="640x480")
    args = p.parse_args(argv)
    shot = _shot()
    out: dict = {"resolution": args.resolution, "runs": args.runs}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        (tmp / "copy").mkdir()
        own, other, copied = head_copy(shot, tmp / "copy")
        shots = {own: shot, other: copied}
        # Dr.Jit's kernel cache and diviseme's caches, empty at first: the cold run fills them
        env = dict(environment(), DRJIT_CACHE_DIR=str(tmp / "drjit"),
                   XDG_CACHE_HOME=str(tmp / "cache"))
        user_cache = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
        probe = user_cache / "diviseme" / "llvm-probe.json"
        if probe.is_file():  # the LLVM probe's verdict is not what is measured here
            (tmp / "cache" / "diviseme").mkdir(parents=True)
            shutil.copy(probe, tmp / "cache" / "diviseme" / probe.name)
        for fmt, path in shots.items():
            if fmt == own:
                load = _load()
                cold = _run(path, tmp / "frames", env, args.resolution)
                out["cold_s"] = {"seconds": round(cold, 2), "load": load,
                                 "head": fmt}
            warm = []
            loads = []
            for _ in range(args.runs):
                loads.append(_load())
                warm.append(_run(path, tmp / "frames", env, args.resolution))
            out[f"warm_{fmt}"] = {"median_s": round(float(np.median(warm)), 2),
                                  "min_s": round(min(warm), 2), "max_s": round(max(warm), 2),
                                  "load": [min(loads), max(loads)]}
            print(f"first frame, {args.resolution}, head as {fmt}: warm {np.median(warm):.2f} s "
                  f"median of {args.runs} ({min(warm):.2f}-{max(warm):.2f}), load average "
                  f"{min(loads)}-{max(loads)}"
                  + (f"; cold {cold:.2f} s" if fmt == own else ""))
        phases = subprocess.run([sys.executable, "-c", _PHASES, str(shots["usdc"]),
                                 args.resolution, str(tmp / "phases.exr")], check=True,
                                env=env, capture_output=True, text=True)
        out["phases_usdc_warm_s"] = json.loads(phases.stdout.strip().splitlines()[-1])
        print("where the warm first frame's time goes (.usdc head): " + ", ".join(
            f"{k} {v:.2f} s" for k, v in out["phases_usdc_warm_s"].items()))
    for key, value in out.items():
        print(f"{key}: {value}")
    return out


if __name__ == "__main__":
    main()
