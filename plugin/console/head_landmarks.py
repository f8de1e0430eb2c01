"""Find a head's landmarks from its geometry and shapes and write them over the asset.

Finds the inner lip centres, the mouth corners, the chin, the nose tip, (when the head
has teeth) upperIncisorEdge and (when it has a tongue) tongueTip: the lips are where the
mesh parts as the jaw opens (au09_jawOpenWide through the mapping), the rest follow from
them; the tongue tip is the point inside the mouth that au04_tongueBetweenTeeth carries
furthest forward, or, when no shape moves the tongue forward, the front-most point of the
tongue of a mesh named like one (the line printed for it says which). Writes a layer that
sublayers the head (the asset untouched) and applies DivisemeFaceLandmarksAPI, and a
picture of the face with the found points (front and side) for a person to check. Use the
layer as the head: diviseme generate ... --head landmarks.usda. The lips are found from the
seam alone, so lips sealed, overlapping or open at rest are found alike. A pick the search
is unsure of is named on one line with why, and the picture shows the points it chose
from (labelled with their indices): --set NAME=INDEX (repeatable) puts a landmark on a
point of the mesh it was found on. Landmarks that fail the head check (off the mouth) are
refused and no layer is written; the picture is written anyway. Without --mapping the
head is driven as diviseme head check chooses (its AU names, else a bundled mapping).

examples:
  diviseme head landmarks avatar.usdc --mapping arkit -o avatar.landmarks.usda
  diviseme head landmarks avatar.usdc --mapping arkit -o lm.usda --plot lm-check.png
  diviseme head landmarks avatar.usdc -o lm.usda --set lowerLipCenter=5517
"""

from __future__ import annotations

import sys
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
    overrides = _overrides(args.set or [])
    db = default_database()
    stage = open_stage(args.head)
    refuse_dense(stage)  # before the gate reads every array of a head it would then refuse
    refuse_unusable(stage, args.head)  # a head whose arrays cannot be posed: one line, no trace
    mapping = args.mapping if args.mapping is not None else _chosen(args, stage, db)
    binding, shape_map = bind_head(args.head, db.au_names, mapping=mapping, stage=stage)
    found = find_landmarks(stage, binding, shape_map)
    for name, index in overrides.items():
        mesh = found.marks.get(name, (str(binding.face_mesh.mesh), 0))[0]
        points = _rest_points(stage, mesh)
        if not 0 <= index < len(points):
            raise UsageError(f"{name}={index}: the mesh <{mesh}> has {len(points)} points "
                             f"(0-{len(points) - 1})", "--set")
        found.override(name, index, points, mesh)
    layer = landmark_layer(Path(args.head), found)
    from pxr import Usd

    title = f"{Path(args.head).name}: landmarks found by diviseme {NAME}"
    problems = [f for f in check_landmarks(head_context(Usd.Stage.Open(layer), mapping))
                if f.is_error]
    if problems:
        plot_landmarks(found, plot, title + " (refused)")
        raise StageError("the landmarks found are not on a mouth (" + "; ".join(
            f.message for f in problems) + f"); {plot} shows them and the candidates: put "
            "one on the right point with --set NAME=INDEX", str(binding.face_mesh.mesh))
    anchor(layer, Path(args.head), out)
    save_layer(layer, out)
    plot_landmarks(found, plot, title)
    for name, (mesh, index) in found.marks.items():
        p = found.positions[name]
        how = f"  ({found.how[name]})" if found.how and name in found.how else ""
        print(f"{name:<17} {mesh} point {index:>6}  at ({p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f}){how}")
    for name, why in found.unsure.items():
        print(f"diviseme {NAME}: unsure of {name}: {why}; check {plot}, and if it is wrong "
              f"rerun with --set {name}=INDEX", file=sys.stderr)
    info(args, f"diviseme {NAME}: wrote {out} and {plot}")
    return 0


def _overrides(items: list[str]) -> dict[str, int]:
    """The NAME=INDEX pairs of --set, checked: a landmark's name and a point index."""
    from ..errors import UsageError
    from ..usd.schema import MOUTH_PART_LANDMARKS, REQUIRED_LANDMARKS

    names = (*REQUIRED_LANDMARKS, *MOUTH_PART_LANDMARKS)
    out = {}
    for item in items:
        name, _, index = item.partition("=")
        if name not in names or not index.strip().isdigit():
            raise UsageError(f"{item!r}: expected NAME=INDEX, NAME one of {', '.join(names)} "
                             "and INDEX a point index", "--set")
        out[name] = int(index)
    return out


def _rest_points(stage, mesh: str):
    from ..heads.calibrate import pose_points

    return pose_points(stage, stage.GetPrimAtPath(mesh), [{}])[0]


def chosen_mapping(args, stage, db, command: str = NAME):
    """The choice head check would make (None when the head does not bind at all), said in
    one line when it is a bundled mapping rather than the head's own AU names."""
    from ..usd.binding import mappable_names, used_action_units
    from ..usd.mapping_names import choose_mapping
    from ..usd.validate.head import head_context

    binding = head_context(stage).binding
    if binding is None:
        return None
    choice = choose_mapping(binding, mappable_names(db.au_names), used_action_units(db))
    if choice.mapping is not None:
        info(args, f"diviseme {command}: mapping {choice.name}: {choice.reason}")
    return choice


def _chosen(args, stage, db):
    """The mapping head check would choose (None: the head's own names)."""
    choice = chosen_mapping(args, stage, db)
    return None if choice is None else choice.mapping


def main(argv: list[str] | None = None) -> int:
    p = parser(NAME, __doc__)
    p.add_argument("head", metavar="HEAD", help="the head asset (.usda/.usdc/.usd)")
    p.add_argument("--mapping", metavar="M",
                   help="AU -> blendshape mapping: a JSON file or a bundled name (arkit, oculus, "
                   "vowels); default: the one head check chooses")
    p.add_argument("-o", "--output", required=True, metavar="LANDMARKS.usda",
                   help="the layer to write over the head")
    p.add_argument("--plot", metavar="PNG", help="the picture to check (default: beside -o)")
    p.add_argument("--set", action="append", metavar="NAME=INDEX",
                   help="put landmark NAME on point INDEX of its mesh (repeatable)")
    p.add_argument("-q", "--quiet", action="store_true", help="no status line on stderr")
    return run(NAME, _body, p.parse_args(argv))
