"""Write a USD shot: the animation layer and a stage composing it over a head.

Reads INPUT (any format `diviseme tracks` reads), runs the generator, and writes two
layers: the animation layer (beside the shot as SHOT.anim.usda, or --layer) holding only
an over of the head's Skeleton with skel:animationSource and a new SkelAnimation of
blendshape weights, one time sample a frame; and the shot stage (-o) whose defaultPrim
/World holds the head, referenced at --prim-path (default /World/<head's name>), with the
animation sublayered over it, the frame rate and range, the audio (--audio) and a camera.
--add-to SHOT adds another character to a shot made before. `usdview SHOT.usda` plays it
(after `eval "$(diviseme env)"` for the bundled head).

Without --head the bundled sample head is used. A head whose blendshapes are named
otherwise is bound through --mapping (a diviseme.Mapping JSON file, or a bundled name
such as arkit) or through DivisemeActionUnitAPI on its shapes. A head missing an action
unit the database uses is refused with the list of what is missing. Nothing is written
when anything fails.
"""

from __future__ import annotations

from . import common
from .shot_options import add_motion_options

EPILOG = """\
examples:
  diviseme generate affluence.json -o shots/affluence/shot.usda
  diviseme generate take3.TextGrid --head char.usda --mapping arkit --audio take3.wav -o take3.usda
  diviseme generate hello.pho --method cohen-massaro --fps 23.976 -o hello.usdc
  diviseme generate line.lab --head char.usda --layer anim/line.usdc -o shot.usda
  diviseme generate bob.json --add-to shot.usda --prim-path /World/chars/bob
"""


def build_parser():

    p = common.parser("generate", __doc__, EPILOG)
    p.add_argument("input", metavar="INPUT", help="timed phoneme file")
    common.add_writer_options(p, output_required=True)
    p.add_argument("--audio", default=None, metavar="WAV",
                   help="sound file played from the first frame (UsdMediaSpatialAudio /Audio)")
    p.add_argument("--text", default="", help="the text spoken (default: the input's own)")
    common.add_reader_options(p)
    common.add_generator_options(p)
    add_motion_options(p)
    return p


def _body(args) -> int:
    from ..pipeline import make_shot

    output, add_to = common.shot_target(args)
    made = make_shot(common.settings_for_input(args), output, layer=args.layer,
                     log=common.logger(args), add_to=add_to)
    paths = made.paths
    common.info(args, f"head: {paths.head} (AUs bound by {paths.mapping}, skeleton {paths.skeleton})")
    common.info(args, f"wrote {paths.anim} and {paths.shot}: frames {paths.start_frame}-"
                      f"{paths.end_frame} at {args.fps} fps")
    return 0


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return common.run("generate", _body, args)
