"""Find a head's landmarks from its geometry and shapes and write them over the asset.

Finds the inner lip centres, the mouth corners, the chin, the nose tip, (when the head
has teeth) upperIncisorEdge and (when it has a tongue) tongueTip: the lips are where the
mesh parts as the jaw opens (au09_jawOpenWide through the mapping), the rest follow from
them; the tongue tip is the point inside the mouth that au04_tongueBetweenTeeth carries
furthest forward, or, when no shape moves the tongue forward, the front-most point of the
tongue of a mesh named like one (the line printed for it says which). Writes a layer that
sublayers the head (the asset untouched) and applies DivisemeFaceLandmarksAPI, and a
picture of the face with the found points (front and side) for a person to check. Use the
layer as the head: diviseme generate ... --head landmarks.usda. Landmarks that fail the
head check (off the mouth) are refused and nothing is written.

examples:
  diviseme head landmarks avatar.usdc --mapping arkit -o avatar.landmarks.usda
  diviseme head landmarks avatar.usdc --mapping arkit -o lm.usda --plot lm-check.png
"""

from __future__ import annotations

from pathlib import Path

from .common import info, parser, run

NAME = "head landmarks"


def _body(args) -> int:
    from ..database import default_database
    from ..errors import StageError, UsageError
    from ..heads.landmarks import find_landmarks, landmark_layer, plot_landmarks, refuse_dense
    from ..usd.anim_layer import LAYER_SUFFIXES, save_layer
    from ..usd.binding import bind_head
    from ..usd.open_stage import open_stage
    from ..usd.overlay import anchor
    from ..usd.validate.gate import refuse_unusable
    from ..usd.validate.head import check_landmarks, head_context

    out = Path(args.output)
    if out.suffix.lower() not in LAYER_SUFFIXES:
        raise UsageError(f"-o must end in {', '.join(LAYER_SUFFIXES)}", str(out))
    plot = Path(args.plot) if args.plot else out.with_suffix(".png")
    db = default_database()
    stage = open_stage(args.head)
    refuse_dense(stage)  # before the gate reads every array of a head it would then refuse
    refuse_unusable(stage, args.head)  # a head whose arrays cannot be posed: one line, no trace
    binding, shape_map = bind_head(args.head, db.au_names, mapping=args.mapping, stage=stage)
    found = find_landmarks(stage, binding, shape_map)
    layer = landmark_layer(Path(args.head), found)
    from pxr import Usd

    problems = [f for f in check_landmarks(head_context(Usd.Stage.Open(layer), args.mapping)) if f.is_error]
    if problems:
        raise StageError("the landmarks found are not on a mouth (" + "; ".join(
            f.message for f in problems) + "); pick them by hand with DivisemeFaceLandmarksAPI",
            str(binding.face_mesh.mesh))
    anchor(layer, Path(args.head), out)
    save_layer(layer, out)
    plot_landmarks(found, plot, f"{Path(args.head).name}: landmarks found by diviseme head "
                                f"landmarks")
    for name, (mesh, index) in found.marks.items():
        p = found.positions[name]
        how = f"  ({found.how[name]})" if found.how and name in found.how else ""
        print(f"{name:<17} {mesh} point {index:>6}  at ({p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f}){how}")
    info(args, f"diviseme {NAME}: wrote {out} and {plot}")
    return 0


def main(argv: list[str] | None = None) -> int:
    p = parser(NAME, __doc__)
    p.add_argument("head", metavar="HEAD", help="the head asset (.usda/.usdc/.usd)")
    p.add_argument("--mapping", metavar="M",
                   help="AU -> blendshape mapping: a JSON file or a bundled name (arkit)")
    p.add_argument("-o", "--output", required=True, metavar="LANDMARKS.usda",
                   help="the layer to write over the head")
    p.add_argument("--plot", metavar="PNG", help="the picture to check (default: beside -o)")
    p.add_argument("-q", "--quiet", action="store_true", help="no status line on stderr")
    return run(NAME, _body, p.parse_args(argv))
