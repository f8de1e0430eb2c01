"""Re-time a shot to another frame rate without generating it again.

Moves every time sample of the shot stage and its animation layers from the shot's rate
to --fps, keeping each key's moment in seconds, and updates the frame range and the
speech data's rate. A shot written with --keys landmarks gives at the new frames exactly
what generating it at the new rate gives; per-frame samples are re-sampled linearly.
The layers are rewritten in place, each atomically.

example: diviseme retime shots/affluence/shot.usda --fps 25
"""

from __future__ import annotations

import argparse

from .common import info, parser, run


def build_parser() -> argparse.ArgumentParser:
    p = parser("retime", __doc__)
    p.add_argument("shot", metavar="SHOT", help="the shot stage (its animation layers follow)")
    p.add_argument("--fps", required=True,
                   help="the new rate: 24, 25, 30, 23.976, 29.97 or a ratio like 30000/1001")
    p.add_argument("-q", "--quiet", action="store_true", help="no status lines on stderr")
    return p


def body(args: argparse.Namespace) -> int:
    from ..usd.retime import retime_shot

    written = retime_shot(args.shot, args.fps)
    info(args, f"diviseme retime: {len(written)} layer(s) now at {args.fps} fps: "
               + ", ".join(str(p) for p in written))
    return 0


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return run("retime", body, args)
