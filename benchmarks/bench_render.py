"""Render benchmark: per-frame overhead over bare Mitsuba, s/frame, scene load, RSS over frames.

The overhead is diviseme's frame (pose the meshes, render, read back, EXR written on the
writer thread while the next frame renders) against bare Mitsuba rendering the same frame:
``mi.load_dict`` of the same scene dict with that frame's posed meshes (made from arrays
posed before the clock starts), ``mi.render`` of the beauty and of the depth, normal and
albedo layers (the same two integrators at the same sample counts) and the EXR written with
Mitsuba's own writer, at the review preset's samples, at each --size. The denoiser's own time is reported
beside it, not in it (bare Mitsuba has none; it buys the samples bench_quality.py compares).
Bare Mitsuba on the scene left static (no re-pose, no rebuild of its acceleration
structure) is timed too, as the floor under both. Blocks of frames alternate so all see
the same load on a shared machine; figures are medians over the blocks with their spread.

Usage: python benchmarks/bench_render.py [--size 320x240 --size 640x480] [--frames 8]
       [--memory-frames 200] [--memory-spp 4]
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent


def _rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * resource.getpagesize() / 2**20


def _peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def _stage(folder: Path) -> Path:
    """The sample shot when it exists, else the test suite's small animated head."""
    shots = sorted((REPO / "sample_stages" / "shots").glob("*/shot.usda"))
    if shots and (REPO / "sample_stages" / "head" / "head.usdc").is_file():
        return shots[0]
    sys.path.insert(0, str(REPO / "tests"))
    from render_fixtures import build_head_stage

    return build_head_stage(folder / "ball.usda")


def posed_dict(shot, frame: float) -> dict:
    """The scene dict of ``shot`` with every mesh as its own arrays posed at ``frame``
    (meshes made by bare_frame, inside its clock)."""
    from pxr import Usd

    tc = Usd.TimeCode(frame)
    meshes = {}
    for item in shot.items:
        pts, normals = shot._posed(item, tc)
        for key in item.parts:  # one Mitsuba mesh a material
            meshes[key] = (item, shot.part_triangles[key], pts, normals)
    rest = {k: v for k, v in shot.scene_dict.items() if k not in meshes}
    return {"rest": rest, "meshes": meshes}


def bare_frame(shot, frame: float, spp: int, folder: Path, layer_spp: int | None = None) -> float:
    """Seconds bare Mitsuba takes for one frame: the scene dict loaded with the frame's posed
    meshes, the beauty and the layers rendered (at ``layer_spp``, None: ``spp``), read back
    and written as an EXR by Mitsuba (float, its defaults)."""
    import mitsuba as mi

    from diviseme.render.scene import mitsuba_mesh

    parts = posed_dict(shot, frame)
    t = time.perf_counter()
    scene = dict(parts["rest"])
    for key, (item, triangles, pts, normals) in parts["meshes"].items():
        scene[key] = mitsuba_mesh(key, item.mesh, pts, normals, mi.load_dict(shot.bsdfs[key]),
                                  shot.cavity_shades.get(key), triangles)
    loaded = mi.load_dict(scene)
    beauty = np.array(mi.render(loaded, seed=0, spp=spp), dtype=np.float32)
    layers = np.array(mi.render(loaded, integrator=mi.load_dict(shot.aov_dict), seed=0,
                                spp=layer_spp or spp), dtype=np.float32)
    img = np.concatenate([beauty, layers], axis=2)
    names = ["R", "G", "B", "A", "Z", "N.X", "N.Y", "N.Z", "albedo.R", "albedo.G", "albedo.B"]
    bitmap = mi.Bitmap(img, pixel_format=mi.Bitmap.PixelFormat.MultiChannel,
                       channel_names=names[:img.shape[2]])
    path = folder / f"bare.{int(frame)}.exr"
    bitmap.write(str(path))
    seconds = time.perf_counter() - t
    os.unlink(path)
    return seconds


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--size", action="append", default=None,
                   help="WxH timed for the overhead (320x240 and 640x480)")
    p.add_argument("--spp", type=int, default=None, help="(the review preset's)")
    p.add_argument("--no-denoise", action="store_true", help="time without the denoiser")
    p.add_argument("--frames", type=int, default=8, help="frames timed for the overhead")
    p.add_argument("--width", type=int, default=640, help="for the memory run")
    p.add_argument("--height", type=int, default=480, help="for the memory run")
    p.add_argument("--memory-frames", type=int, default=200)
    p.add_argument("--memory-spp", type=int, default=4)
    p.add_argument("--variant", default="llvm_ad_rgb")
    args = p.parse_args(argv)

    from diviseme.render import exr
    from diviseme.render.frames import FrameRenderer, Settings
    from diviseme.render.overlap import FrameWriter
    from diviseme.render.quality import render_settings
    from diviseme.render.variants import choose

    review = render_settings("review", args.spp, False if args.no_denoise else None)
    spp, denoise = review["spp"], review["denoise"]
    layer_spp = min(spp, review["aov_spp"] or spp)
    choice = choose(args.variant)
    out: dict = {"variant": choice.variant, "spp": spp, "layer_spp": layer_spp,
                 "denoise": denoise, "denoiser_quality": review["denoiser_quality"],
                 "load_average": [round(v, 2) for v in os.getloadavg()]}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        stage = _stage(tmp)
        out["stage"] = str(stage)
        import mitsuba as mi

        for size in args.size or ["320x240", "640x480"]:
            w, h = (int(v) for v in size.split("x"))
            t = time.perf_counter()
            r = FrameRenderer(stage, Settings(w, h, **review), choice)
            shot = r.shot
            first_frame = int(shot.start)
            layers, stats = r.render(first_frame)
            fig = {"scene_load_s": round(time.perf_counter() - t, 3),
                   "first_frame_kernels_compiled": stats.compiled}
            bare_frame(shot, first_frame, spp, tmp, layer_spp)  # its kernels: compiled once
            np.array(mi.render(shot.scene, seed=0, spp=spp))
            span = max(1, int(shot.end) - first_frame)
            bare, static, ours, denoiser, compiled = [], [], [], [], 0
            block = 2 if args.frames >= 4 else 1  # short blocks: load changes by the second
            for start in range(0, args.frames, block):
                frames = [first_frame + 1 + (start + i) % span for i in range(block)]
                t = time.perf_counter()
                spent = 0.0
                with FrameWriter() as writer:
                    for f in frames:
                        layers, stats = r.render(f)
                        spent += r.denoise_seconds
                        denoiser.append(r.denoise_seconds)
                        compiled += stats.compiled
                        meta = r.metadata(f, stats, 0.0)
                        writer.submit(lambda f=f, layers=layers, meta=meta: exr.write_frame(
                            exr.frame_path(tmp, "bench", f), layers, meta), lambda path: None)
                ours.append((time.perf_counter() - t - spent) / len(frames))
                bare.append(sum(bare_frame(shot, f, spp, tmp, layer_spp) for f in frames)
                            / len(frames))
                t = time.perf_counter()
                for _ in frames:
                    np.array(mi.render(shot.scene, seed=0, spp=spp))
                    np.array(mi.render(shot.scene, integrator=shot.aov_integrator, seed=0,
                                       spp=layer_spp))
                static.append((time.perf_counter() - t) / len(frames))
            b, o, st = (float(np.median(x)) for x in (bare, ours, static))
            fig.update(bare_s_per_frame=round(b, 4), s_per_frame=round(o, 4),
                       overhead_ratio=round(o / b - 1.0, 4), steady_kernels_compiled=compiled,
                       blocks=len(ours), block_frames=block,
                       overhead_spread=[round(float(x), 4) for x in
                                        np.percentile(np.array(ours) / np.array(bare) - 1,
                                                      [0, 100])],
                       bare_static_s_per_frame=round(st, 4))
            if denoise:
                fig["denoise_s_per_frame"] = round(float(np.median(denoiser)), 4)
            fig["load_average_after"] = [round(v, 2) for v in os.getloadavg()]
            out[size] = fig
            print(f"{size}, {spp} spp: diviseme {o:.3f} s/frame (denoiser not counted), bare "
                  f"Mitsuba {b:.3f} s/frame (scene loaded, rendered, written): overhead "
                  f"{100 * (o / b - 1):+.1f} % (blocks {fig['overhead_spread'][0]:+.1%} to "
                  f"{fig['overhead_spread'][1]:+.1%}); the scene left static {st:.3f} s/frame"
                  + (f"; denoiser {fig['denoise_s_per_frame']:.3f} s/frame" if denoise else ""))
            del r

        # Memory over many frames, at fewer samples to keep the run short.
        m = FrameRenderer(stage, Settings(args.width, args.height, args.memory_spp), choice)
        shot = m.shot
        span = max(1, int(shot.end) - int(shot.start) + 1)
        t = time.perf_counter()
        for i in range(1, args.memory_frames + 1):
            f = int(shot.start) + (i - 1) % span
            layers, stats = m.render(f)
            exr.write_frame(exr.frame_path(tmp, "mem", f), layers, m.metadata(f, stats, 0.0))
            if i == 10:
                out["rss_mb_frame_10"] = round(_rss_mb(), 1)
                out["peak_rss_mb_frame_10"] = round(_peak_mb(), 1)
        out["memory_spp"] = args.memory_spp
        out["memory_frames"] = args.memory_frames
        out["memory_s_per_frame"] = round((time.perf_counter() - t) / args.memory_frames, 4)
        out[f"rss_mb_frame_{args.memory_frames}"] = round(_rss_mb(), 1)
        out[f"peak_rss_mb_frame_{args.memory_frames}"] = round(_peak_mb(), 1)
    for key, value in out.items():
        print(f"{key}: {value}")
    return out


if __name__ == "__main__":
    main()
