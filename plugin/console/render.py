"""Render a shot stage to OpenEXR frames with Mitsuba 3.

Builds the Mitsuba scene once from the stage (meshes posed per frame from the UsdSkel
blendshape weights, the stage's camera or a framing camera, its UsdLux lights or a
three-point rig, UsdPreviewSurface materials) and writes OUT/<shot>.<frame>.exr: half-float
RGBA beauty in linear light plus depth, N (normals) and albedo layers, OpenEXR's standard
chromaticities, colorInteropID, worldToCamera, worldToNDC, software and capDate, and the
stage, time code, fps, variant, spp and that frame's AU weights in the header. A size or
camera not given comes from the stage's UsdRenderSettings when it has them. Each frame is written
atomically; --resume keeps frames already complete.

--quality draft|review|final picks the sample count and denoising measured to reach that
preset's quality (render/quality.json); without it a render is at the review preset (denoised)
unless --spp or --denoise says otherwise, and --quality none is no preset (64 spp,
undenoised); --spp and --denoise/--no-denoise override a preset's values. A
denoised frame's RGBA is the denoised picture (what proxies, movies and compositors show);
the raw beauty stays in the frame as the layer raw.R/G/B/A unless --no-keep-raw.

example: diviseme render shot.usda -o renders/ --frames 1001-1072 --quality review
"""

from __future__ import annotations

import argparse
import sys

from ..errors import InputError
from ..pipeline.render import check_size, parse_resolution
from ..render.colorspace import spaces as colour_spaces
from .common import info, parser, run

__all__ = ["build_parser", "main", "check_size", "parse_resolution"]


def build_parser() -> argparse.ArgumentParser:
    p = parser("render", __doc__)
    p.add_argument("stage", help="shot stage (.usda/.usdc/.usd)")
    p.add_argument("-o", "--output", required=True,
                   help="folder for the EXR frames (named <shot>.<frame>.exr), or a frame "
                        "pattern: renders/say.####.exr, renders/say.%%04d.exr, say.@@@@.exr")
    p.add_argument("-f", "--frames", default=None,
                   help="farm syntax: 1001-1072, 1001-1072x2, 1001:1072, 1001,1010,1020-1030 "
                        "(default: the stage's whole range)")
    p.add_argument("--resolution", default=None,
                   help="WIDTHxHEIGHT (the stage's UsdRenderSettings, else 640x480)")
    p.add_argument("--spp", type=int, default=None,
                   help="samples per pixel (the preset's; 64 with --quality none); 0: the "
                        "preset's, for farm templates that must pass a number")
    p.add_argument("--quality", choices=["none", "draft", "review", "final"], default=None,
                   help="a preset of samples and denoising measured for that quality "
                        "(default: review, unless --spp or --denoise is given; none: no "
                        "preset, 64 spp undenoised)")
    p.add_argument("--denoise", action=argparse.BooleanOptionalAction, default=None,
                   help="denoise with Open Image Denoise (OptiX on CUDA) "
                        "(default: the preset's; off with --quality none)")
    p.add_argument("--keep-raw", action=argparse.BooleanOptionalAction, default=True,
                   help="keep the undenoised beauty as the layer raw.RGBA (on)")
    p.add_argument("--variant", default=None,
                   help="Mitsuba variant, e.g. cuda_ad_rgb, llvm_ad_rgb, scalar_rgb "
                        "(default: the fastest that works here)")
    p.add_argument("--seed", type=int, default=0, help="sampler seed, the same every frame (0)")
    p.add_argument("--camera", default=None,
                   help="prim path of the camera to use (the stage's UsdRenderSettings camera, "
                        "else its first camera)")
    p.add_argument("--colorspace", choices=sorted(colour_spaces()), default=None,
                   help="the beauty's and albedo's colour space (lin_rec709; acescg: ACEScg, "
                        "AP1 primaries), tagged in the header")
    p.add_argument("--threads", type=int, default=None,
                   help="render threads (default: every core); 1 makes a repeat render under heavy "
                        "CPU load far less likely to draw another noise pattern, at about "
                        "twice the time a frame")
    p.add_argument("--compression", choices=["zip", "dwaa", "piz", "none"], default="zip")
    p.add_argument("--resume", action="store_true", help="skip frames already complete")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress output (farm logs)")
    p.add_argument("--preview", action="store_true",
                   help="then make the review proxies, contact sheet and movie of this shot's "
                        "frames (OUT/review)")
    return p


def body(args: argparse.Namespace) -> int:
    check_output(args.output)
    from ..pipeline import RenderSettings, preview, render
    from ..render.quality import sample_settings

    if args.spp == 0:  # a farm job parameter's "not given"
        args.spp = None
    if args.threads is not None and args.threads < 1:
        raise InputError(f"--threads must be 1 or more, not {args.threads}")
    w, h = check_size(args.resolution, args.spp) or (None, None)
    spp, denoise = sample_settings(args.quality, args.spp, args.denoise)
    # the flags as given: the library resolves the preset, its layer samples and its
    # denoiser quality included (resolved here, --spp and --denoise would read as given)
    settings = RenderSettings(w, h, args.spp, args.seed, args.compression, args.camera,
                              args.variant, args.denoise, args.keep_raw, args.colorspace,
                              threads=args.threads, quality=args.quality)
    log = common_log(args)
    result = render(args.stage, args.output, args.frames, settings, resume=args.resume, log=log,
                    progress=None if args.quiet else sys.stderr)
    steady = result.frame_seconds[1:] or result.frame_seconds
    if result.written:
        k = result.kernels
        reuse = ""
        if len(k) > 1 and k[0].launched:
            later = sum(s.compiled for s in k[1:])
            reuse = (f"; Dr.Jit compiled {k[0].compiled} kernels on the first frame and "
                     f"{later} on the {len(k) - 1} after it")
        preset = f", --quality {args.quality}" if args.quality not in (None, "none") else ""
        info(args, f"diviseme render: {len(result.written)} frame(s) written to {args.output}, "
                   f"{spp} spp{', denoised' if denoise else ''}{preset}, "
                   f"{sum(steady) / len(steady):.2f} s/frame{reuse}")
    if args.preview:

        from ..render.patterns import output_pattern
        from ..render.review import shots_of
        from .preview import summarise

        folder = output_pattern(args.output, "shot").folder
        # only this shot's sequence: other shots rendered into the same folder are not asked for
        made = preview(folder, folder / "review", log=log,
                       shots=shots_of(folder, result.written + result.skipped))
        summarise(args, "render", made)
    return 0


def common_log(args: argparse.Namespace):
    """Status lines prefixed with the command's name, silenced by --quiet."""
    return lambda m: info(args, f"diviseme render: {m}")


def check_output(output: str) -> None:
    """Refuse, before anything is read, an -o that is neither a folder nor a frame pattern."""
    from ..render.patterns import output_pattern

    output_pattern(output, "shot")


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return run("render", body, args)
