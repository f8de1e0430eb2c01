"""Calibrate a mapping on a head: gains that make each AU meet the articulation table.

Measures what each shape the mapping names does to the head's landmarks (through
UsdSkel), speaks every phoneme of the articulation table (data/articulation.json) in a few
contexts, and solves the mapping's gains (non-negative, at most 1, on the shapes it
already uses) so that the frames the table judges meet it with a margin. Prints the
before/after values in mm per AU and per phoneme class, says which living-head features
the head lacks, and writes the calibrated mapping (the input's reasons kept). A head
without the mapping's optional tongueOut gets the procedural one in memory first, as
head bake adds it, so the dental AU's tongueOut gain is fitted on the shape it will drive. The head
needs face landmarks (diviseme head landmarks), upperIncisorEdge for the labiodentals
and tongueTip with it for the dentals. The aperture counts from the head's own closed lips
(data/closure.json: the rest where the lips touch or overlap at rest, else the lowest the
shapes reach), so lips that overlap at rest close by the table. A fit that puts an AU
outside the bounds of data/calibration.json (fit_bounds: e.g. a rounding that leaves 2 %
of the mouth's width) is refused, naming the AU and the value, and nothing is written.
The mapping's shapes are matched to the head's names (aliases, and jawOpen from an open
vowel where the head has none), and the calibrated mapping names the head's own shapes.

examples:
  diviseme head landmarks avatar.usdc --mapping arkit -o avatar.landmarks.usda
  diviseme head calibrate avatar.landmarks.usda --mapping arkit -o avatar.mapping.json
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from .common import info, parser, run

NAME = "head calibrate"


def _fmt(value) -> str:
    return "-" if value is None else f"{value:.2f}"


def _print_tables(result, summary) -> None:
    keys = ("aperture_mm", "width_ratio", "protrusion_mm", "lip_teeth_mm", "tongue_visible_mm")
    print("per AU at weight 1 (before -> after): aperture mm, width ratio, protrusion mm, "
          "lip-teeth mm, tongue tip in front of the teeth mm")
    for au in result.au_names:
        b, a = result.au_values(result.before, au), result.au_values(result.after, au)
        cells = "  ".join(f"{_fmt(b[k]):>6} -> {_fmt(a[k]):<6}" for k in keys)
        print(f"  {au:<26} {cells}")
    print("per phoneme class at the judged frames (min..max, passes):")
    for row in summary:
        sides = []
        for when in ("before", "after"):
            s = row[when]
            span = f"{s['min']:.2f}..{s['max']:.2f}" if s["n"] else "unmeasured"
            sides.append(f"{span} ({s['ok']}/{s['n']})")
        print(f"  {row['class']:<15} {row['quantity']:<14} {row['range']:<9} "
              f"{sides[0]:<22} -> {sides[1]}")


def _body(args) -> int:
    from ..atomic import write_text
    from ..database import default_database
    from ..datafiles import load_json
    from ..errors import StageError
    from ..heads.calibrate import calibrate, class_summary, mapping_document, mapping_text
    from ..heads.landmarks import refuse_dense
    from ..heads.tongue import ensure_tongue_out, needs_tongue_out
    from ..usd.binding import bind_head
    from ..usd.mapping import SCHEMA, _find, load_mapping
    from ..usd.mapping_names import resolve_names
    from ..usd.open_stage import open_stage
    from ..usd.schema import LANDMARKS_API
    from ..usd.validate.gate import refuse_unusable
    from ..usd.validate.head import check_living, head_context

    db = default_database()
    stage = open_stage(args.head)
    refuse_dense(stage, NAME)  # it poses every point of the head for every shape
    refuse_unusable(stage, args.head)  # a head whose arrays cannot be posed: one line, no trace
    if args.mapping is None:
        args.mapping = _chosen_name(args, stage, db)
    mapping = load_mapping(args.mapping, db.au_names)
    raw = load_json(_find(args.mapping), SCHEMA)
    binding, shape_map = bind_head(args.head, db.au_names, mapping=mapping, stage=stage)
    mapping = resolve_names(mapping, binding).mapping  # the head's own names for its shapes
    face = stage.GetPrimAtPath(binding.face_mesh.mesh)
    if face.HasAPI(LANDMARKS_API) and needs_tongue_out(binding, shape_map):  # as head bake adds it
        stage.SetEditTarget(stage.GetSessionLayer())
        binding, _, _ = ensure_tongue_out(
            stage, binding, shape_map,
            lambda: bind_head(args.head, db.au_names, mapping=mapping, stage=stage),
            lambda line: info(args, f"diviseme {NAME}: {line}"))
    result = calibrate(stage, binding, mapping, db.au_names)
    wild = result.out_of_bounds()
    if wild:
        au, quantity, value, (low, high) = wild[0]
        more = f" (and {len(wild) - 1} more)" if len(wild) > 1 else ""
        raise StageError(f"the fit puts {au} at {quantity} {value:.2f}, outside the bounds "
                         f"{low:g}..{high:g} of data/calibration.json fit_bounds{more}; nothing "
                         "written: check the landmarks (head landmarks --plot) and the mapping's "
                         "shapes", args.head)
    summary = class_summary(result)
    doc = mapping_document(raw, result, mapping, Path(args.head).name)
    write_text(args.output, mapping_text(doc))
    failing = len(result.failures(result.after))
    if args.json:
        print(json.dumps({"head": args.head, "mapping": args.mapping, "output": args.output,
                          "cost": {"before": result.cost[0], "after": result.cost[1]},
                          "failing_frames": failing, "classes": summary,
                          "notes": result.notes}, indent=2))
    else:
        _print_tables(result, summary)
        for note in result.notes:
            print(f"note: {note}")
        ctx = head_context(stage, mapping)
        for f in check_living(ctx):
            print(f"off: {f.message}")
    info(args, f"diviseme {NAME}: wrote {args.output}: {failing} judged frame(s) still outside "
               f"the table (cost {result.cost[0]:.2f} -> {result.cost[1]:.2f})")
    return 0


def _chosen_name(args, stage, db) -> str:
    """The bundled mapping head check chooses for this head; a head that binds by its own AU
    names has no mapping file to calibrate."""
    from ..errors import StageError
    from .head_landmarks import chosen_mapping

    choice = chosen_mapping(args, stage, db, NAME)
    if choice is None or choice.mapping is None:
        why = "binds its AUs by their own names" if choice is not None else "binds no AUs"
        raise StageError(f"the head {why}, so there is no bundled mapping to calibrate; "
                         "give --mapping (a JSON file or arkit, oculus, vowels)", args.head)
    return choice.name


def main(argv: list[str] | None = None) -> int:
    p = parser(NAME, __doc__)
    p.add_argument("head", metavar="HEAD", help="the head (with landmarks) to calibrate on")
    p.add_argument("--mapping", metavar="M",
                   help="the mapping to calibrate: a JSON file or a bundled name (arkit, oculus, "
                   "vowels); default: the one head check chooses")
    p.add_argument("-o", "--output", required=True, metavar="MAPPING.json",
                   help="the calibrated mapping to write")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.add_argument("-q", "--quiet", action="store_true", help="no status line on stderr")
    return run(NAME, _body, p.parse_args(argv))


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
