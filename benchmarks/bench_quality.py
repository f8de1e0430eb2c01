"""Quality presets: pick and check them against a high-sample reference; equal-quality speed-up.

Renders the sample shot's head (whatever ``sample_stages`` holds) at a rest frame, an open
vowel and a bilabial: a reference at --reference-spp without denoising (another seed), then
every candidate sample count raw and denoised, and scores each by face-region SSIM
(``diviseme.render.quality.face_ssim``). For each preset with a target it prints the cheapest
denoised and the cheapest raw setting that reach it at all three frames, checks the committed
``render/quality.json`` (an error when a preset misses its target), then times, side by side at each --time-size, bare Mitsuba at the raw
setting that reaches the review target against diviseme's review preset (pose, render,
denoise, EXR), and also against the raw count that reaches the SSIM the review preset
measured (equal SSIM). At the lower counts it compares OIDN's ways with the albedo and
normal guides (noisy, clean, prefiltered). The time to the first frame is
bench_first_frame.py's. With --crop PNG it writes reference | raw | denoised of the mouth.

Usage: python benchmarks/bench_quality.py [--width 240 --height 180] [--crop out.png]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from fractions import Fraction
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
#: square counts: the renderer stratifies those (render/camera.py), at a fraction of the noise
CANDIDATES = (1, 4, 9, 16, 64, 144, 196, 256, 324, 1024)
#: OIDN's ways with the albedo and normal guides, compared at the lower sample counts
GUIDES = {"noisy": {"prefilter": False, "clean_aux": False},
          "clean": {"prefilter": False, "clean_aux": True},
          "prefiltered": {"prefilter": True}}
GUIDES_UP_TO = 16  # spp
OPEN_VOWELS = ("A:", "{", "a", "V", "aI", "aU", "O:", "Q")  # most open first
BILABIALS = ("m", "p", "b")


def sample_shot() -> Path:
    shots = sorted((REPO / "sample_stages" / "shots").glob("*/shot.usda"))
    named = [s for s in shots if s.parent.name == "all-visemes"]
    if not (named or shots):
        raise SystemExit("bench_quality: no sample shot; run 'make samples'")
    return (named or shots)[0]


def pick_frames(stage: Path) -> dict[str, int]:
    """The rendered frame nearest the middle of the first open vowel and bilabial, and the
    first frame (silence) as rest."""
    from diviseme.render.review import read_speech
    from diviseme.render.scene import open_stage

    st = open_stage(stage)
    speech = read_speech(str(stage), Fraction(st.GetFramesPerSecond() or 24))
    out = {"rest": int(st.GetStartTimeCode())}
    for label, wanted in (("open vowel", OPEN_VOWELS), ("bilabial", BILABIALS)):
        found = [(wanted.index(sym), start, end, sym) for sym, start, end in speech.phones
                 if sym in wanted]
        if found:
            _, start, end, sym = min(found)
            out[f"{label} /{sym}/"] = int(round(speech.start_frame
                                                + (start + end) / 2 * float(speech.fps)))
    return out


def _crop(ref, raw, clean, target: Path) -> None:
    """Reference | raw | denoised, the lower middle of the head, enlarged 2x, as a PNG."""
    import OpenImageIO as oiio

    from diviseme.render.quality import display_rgb, face_region

    rows, cols = np.nonzero(face_region(ref))
    r0, r1 = rows.min(), rows.max()
    c0, c1 = cols.min(), cols.max()
    top, bottom = r0 + int(0.5 * (r1 - r0)), r0 + int(0.9 * (r1 - r0))
    left, right = c0 + int(0.2 * (c1 - c0)), c0 + int(0.8 * (c1 - c0))
    tiles = []
    for img in (ref, raw, clean):
        tile = display_rgb(img)[top:bottom, left:right]
        tiles.append(np.repeat(np.repeat(tile, 2, 0), 2, 1))
    gap = np.ones((tiles[0].shape[0], 4, 3))
    strip = np.concatenate([tiles[0], gap, tiles[1], gap, tiles[2]], axis=1)
    buf = oiio.ImageBuf(oiio.ImageSpec(strip.shape[1], strip.shape[0], 3, oiio.FLOAT))
    buf.set_pixels(oiio.ROI(), np.ascontiguousarray(strip, np.float32))
    from diviseme.atomic import atomic_path

    with atomic_path(target) as tmp:
        buf.write(str(tmp), oiio.UINT8)


def time_side_by_side(stage: Path, choice, review, raw_spp: int, equal_spp: int | None,
                      sizes: list[str], time_frames: int) -> dict:
    """Seconds a frame of the review preset (pose, render, denoise, EXR) against bare
    Mitsuba at ``raw_spp`` (the review target's raw count) and ``equal_spp`` (the count
    at the SSIM the preset measured), frames alternating so all see the same load."""
    import mitsuba as mi

    from diviseme.render import exr
    from diviseme.render.frames import FrameRenderer, Settings
    from diviseme.render.overlap import FrameWriter
    from diviseme.render.quality import render_settings

    timing: dict = {}
    raw_counts = sorted({raw_spp, equal_spp or raw_spp})
    with tempfile.TemporaryDirectory() as tmp:
        for size in sizes:
            tw, th = (int(v) for v in size.split("x"))
            ours = FrameRenderer(stage, Settings(tw, th, **render_settings(review.name, None,
                                                                           None)), choice)
            bare = FrameRenderer(stage, Settings(tw, th, raw_spp), choice)
            first = int(ours.shot.start)
            ours.render(first)
            for n in raw_counts:
                mi.render(bare.shot.scene, seed=0, spp=n)
            t_ours, t_bare = [], {n: [] for n in raw_counts}
            with FrameWriter() as writer:
                for i in range(time_frames):  # alternate, so all see the same load
                    f = first + 1 + i
                    t = time.perf_counter()
                    layers, stats = ours.render(f)
                    meta = ours.metadata(f, stats, 0.0)
                    writer.submit(lambda f=f, layers=layers, meta=meta: exr.write_frame(
                        exr.frame_path(tmp, "q", f), layers, meta), lambda path: None)
                    t_ours.append(time.perf_counter() - t)
                    for n in raw_counts:
                        t = time.perf_counter()
                        np.array(mi.render(bare.shot.scene, seed=0, spp=n))
                        t_bare[n].append(time.perf_counter() - t)
                t = time.perf_counter()
            t_ours[-1] += time.perf_counter() - t  # the last write's wait
            o = float(np.median(t_ours))
            entry = {"review_s_per_frame": round(o, 3), "frames": time_frames,
                     "review_spread_s": [round(min(t_ours), 3), round(max(t_ours), 3)],
                     "load": round(os.getloadavg()[0], 2)}
            for n in raw_counts:
                b = float(np.median(t_bare[n]))
                entry[f"bare_{n}spp_s_per_frame"] = round(b, 3)
                entry[f"speedup_against_{n}spp"] = round(b / o, 2)
            if equal_spp:
                entry["speedup_equal_ssim"] = entry[f"speedup_against_{equal_spp}spp"]
            entry["speedup_at_target"] = entry[f"speedup_against_{raw_spp}spp"]
            timing[size] = entry
            print(f"{size}: review preset {o:.3f} s/frame; bare Mitsuba "
                  + ", ".join(f"at {n} spp {entry[f'bare_{n}spp_s_per_frame']:.3f} s/frame "
                              f"({entry[f'speedup_against_{n}spp']:.2f}x)" for n in raw_counts))
            del ours, bare
    return timing


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--width", type=int, default=240)
    p.add_argument("--height", type=int, default=180)
    p.add_argument("--reference-spp", type=int, default=1024)
    p.add_argument("--candidates", default=",".join(map(str, CANDIDATES)))
    p.add_argument("--time-size", action="append", default=None,
                   help="WxH for the side-by-side timing (240x180 and 640x480)")
    p.add_argument("--time-frames", type=int, default=3, help="timed frames a size (median)")
    p.add_argument("--crop", default=None, help="write reference | raw | denoised here")
    p.add_argument("--timing-only", default=None, metavar="RAW[,EQUAL]",
                   help="only the side-by-side timing, against these raw counts (those an "
                        "earlier run found: the review target's and the equal-SSIM one)")
    args = p.parse_args(argv)
    sizes = args.time_size or ["240x180", "640x480"]
    if args.timing_only:
        from diviseme.render.quality import presets
        from diviseme.render.variants import choose

        counts = [int(v) for v in args.timing_only.split(",")]
        timing = time_side_by_side(sample_shot(), choose("llvm_ad_rgb"), presets()["review"],
                                   counts[0], counts[-1] if len(counts) > 1 else None, sizes,
                                   args.time_frames)
        print(f"timing: {timing}")
        return {"timing": timing}

    from diviseme.render.denoise import OidnDenoiser, denoise_layers
    from diviseme.render.frames import FrameRenderer, Settings
    from diviseme.render.mouth import box_mask, mouth_box
    from diviseme.render.quality import (
        OIDN_QUALITIES,
        face_ssim,
        presets,
        region_ssim,
        render_settings,
    )
    from diviseme.render.variants import choose

    choice = choose("llvm_ad_rgb")
    stage = sample_shot()
    frames = pick_frames(stage)
    w, h = args.width, args.height
    out: dict = {"stage": str(stage.relative_to(REPO)), "size": f"{w}x{h}",
                 "reference_spp": args.reference_spp, "frames": dict(frames)}
    print(f"stage {out['stage']}, {w}x{h}, frames {frames}")
    t = time.perf_counter()
    ref_r = FrameRenderer(stage, Settings(w, h, args.reference_spp, seed=1), choice)
    refs = {k: ref_r.render(f)[0]["RGBA"] for k, f in frames.items()}
    out["reference_seconds"] = round(time.perf_counter() - t, 1)
    # where the eye looks: the mouth's box from the posed lip landmarks (render/mouth.py)
    boxes = {k: mouth_box(ref_r.shot, f, w, h) for k, f in frames.items()}
    masks = {k: box_mask(b, w, h) for k, b in boxes.items()}
    out["mouth_boxes"] = {k: list(b) if b else None for k, b in boxes.items()}

    def mouth(img, k):
        return region_ssim(img, refs[k], masks[k]) if boxes[k] else float("nan")
    del ref_r
    denoiser = OidnDenoiser.configured()  # render/quality.json's denoiser entry
    out["denoiser"] = denoiser.name
    quality = denoiser.quality
    guides = {name: OidnDenoiser(quality, **kw) for name, kw in GUIDES.items()}
    guide_scores: dict[str, dict[int, float]] = {name: {} for name in GUIDES}
    guide_seconds: dict[str, list[float]] = {name: [] for name in GUIDES}
    scores: dict[str, dict[int, float]] = {"raw": {}, "denoised": {}}
    mouth_scores: dict[str, dict[int, float]] = {"raw": {}, "denoised": {}}
    keep = {}
    committed = presets()
    candidates = {int(s) for s in args.candidates.split(",")}
    for spp in sorted(candidates | {p.spp for p in committed.values()}):
        r = FrameRenderer(stage, Settings(w, h, spp), choice)
        raw_s, den_s, raw_m, den_m = [], [], [], []
        for k, f in frames.items():
            layers, _ = r.render(f)
            clean = denoise_layers(layers, denoiser, keep_raw=False)["RGBA"]
            raw_s.append(face_ssim(layers["RGBA"], refs[k]))
            den_s.append(face_ssim(clean, refs[k]))
            raw_m.append(mouth(layers["RGBA"], k))
            den_m.append(mouth(clean, k))
            keep[(spp, k)] = (layers["RGBA"], clean)
            if spp <= GUIDES_UP_TO:
                for name, other in guides.items():
                    t = time.perf_counter()
                    img = denoise_layers(layers, other, keep_raw=False)["RGBA"]
                    guide_seconds[name].append(time.perf_counter() - t)
                    guide_scores[name].setdefault(spp, 1.0)
                    guide_scores[name][spp] = min(guide_scores[name][spp],
                                                  face_ssim(img, refs[k]))
        scores["raw"][spp], scores["denoised"][spp] = min(raw_s), min(den_s)
        mouth_scores["raw"][spp], mouth_scores["denoised"][spp] = min(raw_m), min(den_m)
        print(f"spp {spp:4d}: worst-frame face SSIM raw {min(raw_s):.4f}, "
              f"denoised {min(den_s):.4f}; mouth raw {min(raw_m):.4f}, denoised "
              f"{min(den_m):.4f}" + ("; guides " + ", ".join(
                  f"{n} {guide_scores[n][spp]:.4f}" for n in GUIDES) if spp in
                  guide_scores["noisy"] else ""))
    out["ssim"] = {kind: {str(s): round(v, 4) for s, v in d.items()} for kind, d in scores.items()}
    out["mouth_ssim"] = {kind: {str(s): round(v, 4) for s, v in d.items()}
                         for kind, d in mouth_scores.items()}

    # The denoised presets as they render: their own layer samples and OIDN quality; and at
    # the review preset's spp, how many layer samples and which OIDN quality the guides need.
    own: dict[str, tuple[float, float]] = {}
    for name, preset in committed.items():
        if preset.denoise:
            r = FrameRenderer(stage, Settings(w, h, **render_settings(name, None, None)), choice)
            imgs = {k: r.render(f)[0]["RGBA"] for k, f in frames.items()}
            own[name] = (min(face_ssim(imgs[k], refs[k]) for k in frames),
                         min(mouth(imgs[k], k) for k in frames))
    review_spp = committed["review"].spp
    layer_counts = sorted({1, committed["review"].aov_spp or review_spp, review_spp})
    out["review_guides"] = {}
    for n in layer_counts:
        r = FrameRenderer(stage, Settings(w, h, review_spp, aov_spp=n), choice)
        layers = {k: r.render(f)[0] for k, f in frames.items()}
        for q in OIDN_QUALITIES:
            d = OidnDenoiser.configured(q)
            t = time.perf_counter()
            imgs = {k: denoise_layers(layers[k], d, keep_raw=False)["RGBA"] for k in frames}
            seconds = (time.perf_counter() - t) / len(frames)
            entry = {"face": round(min(face_ssim(imgs[k], refs[k]) for k in frames), 4),
                     "mouth": round(min(mouth(imgs[k], k) for k in frames), 4),
                     f"denoise_s_{w}x{h}": round(seconds, 3)}
            out["review_guides"][f"layers {n} spp, {q}"] = entry
            print(f"review spp {review_spp}, layers at {n} spp, OIDN {q}: worst face SSIM "
                  f"{entry['face']:.4f}, mouth {entry['mouth']:.4f}, {seconds:.3f} s")
    out["guides"] = {name: {"ssim": {str(s): round(v, 4) for s, v in guide_scores[name].items()},
                            f"denoise_s_{w}x{h}": round(float(np.median(guide_seconds[name])), 3)}
                     for name in GUIDES if guide_seconds[name]}

    def cheapest(kind: str, target: float) -> int | None:
        ok = [s for s, v in sorted(scores[kind].items()) if v >= target]
        return ok[0] if ok else None

    out["presets"], checks = {}, []
    for name, preset in committed.items():
        entry: dict = {"spp": preset.spp, "denoise": preset.denoise}
        if preset.min_ssim is not None:
            entry["min_ssim"] = preset.min_ssim
            entry["cheapest_denoised_spp"] = cheapest("denoised", preset.min_ssim)
            entry["cheapest_raw_spp"] = cheapest("raw", preset.min_ssim)
            have = own[name][0] if name in own else scores["raw"].get(preset.spp)
            entry["measured_ssim"] = None if have is None else round(have, 4)
            if name in own:
                entry["measured_mouth_ssim"] = round(own[name][1], 4)
            entry["meets"] = have is not None and have >= preset.min_ssim
            checks.append(entry["meets"])
        out["presets"][name] = entry
        print(f"preset {name}: {entry}")
    out["presets_ok"] = all(checks)

    review = committed["review"]
    raw_spp = cheapest("raw", review.min_ssim) or max(scores["raw"])
    out["review_raw_equal_quality_spp"] = raw_spp
    # equal SSIM: the cheapest raw count that reaches what the review preset measured
    reached = own["review"][0] if "review" in own else scores["raw"][review.spp]
    equal_spp = cheapest("raw", reached)
    out["review_raw_equal_ssim_spp"] = equal_spp
    if "review" in own:  # the same for the mouth's box alone
        ok = [s for s, v in sorted(mouth_scores["raw"].items()) if v >= own["review"][1]]
        out["review_raw_equal_mouth_ssim_spp"] = ok[0] if ok else None
    print(f"review preset: worst face SSIM {reached:.4f}; raw reaches the target "
          f"{review.min_ssim} at {raw_spp} spp and {reached:.4f} at "
          f"{equal_spp if equal_spp else 'no candidate'} spp")
    if args.crop:
        k = next(k for k in frames if k.startswith("open vowel"))
        raw_img = keep[(review.spp, k)][0]
        _crop(refs[k], raw_img, keep[(review.spp, k)][1], Path(args.crop))
        print(f"crop written to {args.crop}")

    out["timing"] = time_side_by_side(stage, choice, review, raw_spp, equal_spp, sizes,
                                      args.time_frames)
    for key, value in out.items():
        print(f"{key}: {value}")
    missed = [f"{name} (SSIM {e['measured_ssim']} < {e['min_ssim']})"
              for name, e in out["presets"].items() if e.get("meets") is False]
    if missed:  # make bench fails: a committed preset no longer reaches its target
        raise RuntimeError(f"render/quality.json presets miss their targets: {', '.join(missed)}")
    return out


if __name__ == "__main__":
    main()
