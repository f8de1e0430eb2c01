"""Measure the mouth of a shot at every frame: lip aperture, mouth width, lip protrusion.

Poses the face mesh (the one with DivisemeFaceLandmarksAPI) through USD's own UsdSkel
blendshape and skinning queries at every frame of STAGE, and reports in millimetres (by
the stage's metersPerUnit): the lip aperture (upper to lower inner lip centre), the mouth
width (corner to corner) and the lip protrusion (forward travel of the lip centres from
rest along the face's forward axis) and the lip-teeth distance (lowerLipCenter to the
upperIncisorEdge landmark of the upper-teeth mesh, "-" when the head names none) and the
tongue tip in front of that edge along the face's forward axis (tongueTip of the tongue's
mesh; negative behind it, "-" without it), with the phoneme sounding at each frame (from
the animation's DivisemeSpeechAPI).

--json prints {"frames": [{"frame", "time", "phoneme", "aperture_mm", "width_mm",
"protrusion_mm", "lip_teeth_mm", "tongue_visible_mm"}, ...], "peaks": ..., "rest": ...,
"vowel_targets": ..., "phonemes": ...}; otherwise a table.
--check judges every phone against the articulation table (data/articulation.json, or
--table FILE) at the frame nearest its centre, with the relations its aperture ranges ask
for (the largest aperture of the syllable; half the vowel's target between two contacts),
reports each frame that leaves it (phoneme, frame, value, range or the neighbour frame
that was larger) and exits 1 if any does; with --json the judgements are added under
"check".
--plot draws the curves over the phoneme timeline into a PNG; when the animation
holds the living head (emotion, brow and blink shapes, joint rotations), they get lanes
of their own under the curves.
"""

from __future__ import annotations

import json
import sys

from . import common

EPILOG = """\
examples:
  diviseme measure sample_stages/shots/affluence/shot.usda
  diviseme measure shot.usda --json > mouth.json
  diviseme measure shot.usda --plot mouth.png --frames 1001-1048
  diviseme measure shot.usda --check
"""


def build_parser():
    p = common.parser("measure", __doc__, EPILOG)
    p.add_argument("stage", metavar="STAGE", help="a shot stage (head + animation)")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.add_argument("--plot", default=None, metavar="PNG", help="also draw the curves into PNG")
    p.add_argument("--mesh", default=None, metavar="PATH",
                   help="the face mesh prim (default: the first with DivisemeFaceLandmarksAPI)")
    p.add_argument("--frames", default=None, metavar="RANGE",
                   help="frames to measure, e.g. 1001-1072x2 (default: the stage's range)")
    p.add_argument("--check", action="store_true",
                   help="judge each phone against the articulation table; exit 1 on a departure")
    p.add_argument("--table", default=None, metavar="FILE",
                   help="the articulation table for --check (default: the bundled one)")
    p.add_argument("-q", "--quiet", action="store_true", help="no status lines on stderr")
    return p


def _table(m) -> str:
    lines = [f"{'frame':>6} {'time':>8} {'phoneme':>7} {'aperture':>9} {'width':>8} "
             f"{'protrusion':>10} {'lip-teeth':>9} {'tongue':>7}   (mm)"]
    for f in m.frames:
        teeth = "-" if f.lip_teeth_mm is None else f"{f.lip_teeth_mm:.2f}"
        tongue = "-" if f.tongue_visible_mm is None else f"{f.tongue_visible_mm:.2f}"
        lines.append(f"{f.frame:>6} {f.time:>8.3f} {f.phoneme or '-':>7} {f.aperture_mm:>9.2f} "
                     f"{f.width_mm:>8.2f} {f.protrusion_mm:>10.2f} {teeth:>9} {tongue:>7}")
    return "\n".join(lines) + "\n"


def _body(args) -> int:
    from ..framerate import parse_frame_range
    from ..measure.mouth import TONGUE_SHOWS_MM, measure_stage

    frames = parse_frame_range(args.frames) if args.frames else None
    table = None
    if args.check or args.table:
        from ..articulation import load_articulation

        table = load_articulation(args.table)
    m = measure_stage(args.stage, mesh=args.mesh, frames=frames)
    if m.closed_mm:  # the zero is not the lips' contact: say where it is
        common.info(args, f"{args.stage}: the aperture counts from the head's closed lips: "
                          f"{m.closure}")
    if args.plot:
        from ..measure.plot import plot_measurement, stage_motion

        plot_measurement(m, args.plot, motion=stage_motion(m))
        common.info(args, f"wrote {args.plot}")
    if table is None:
        sys.stdout.write(json.dumps(m.to_json_dict(), indent=1) + "\n" if args.json else _table(m))
        return 0
    from ..measure.check import judge

    judged = judge(m, table)
    failed = [j for j in judged if not j.ok]
    if m.teeth is None and any("lip_teeth_mm" in c.ranges for c in table.classes):
        common.info(args, f"{args.stage}: lip_teeth_mm not judged: no mesh names the "
                          "upperIncisorEdge landmark (see docs/articulation.md)")
    if m.tongue is None and any("tongue_visible_mm" in c.ranges for c in table.classes):
        common.info(args, f"{args.stage}: tongue_visible_mm not judged: no mesh names the "
                          "tongueTip landmark (with upperIncisorEdge; see docs/articulation.md)")
    elif (m.tongue_reach_mm is not None and not m.tongue_shows
          and any("tongue_visible_mm" in c.ranges for c in table.classes)):
        common.info(args, f"{args.stage}: tongue_visible_mm not judged on this head: no channel "
                          f"of the shot carries tongueTip forward of the upper incisors "
                          f"({m.tongue_reach_mm:.1f} mm at most, a tongue shape shows it "
                          f"{TONGUE_SHOWS_MM:g} mm or more), so T D cannot show the tongue; "
                          "'diviseme head bake' adds a procedural tongueOut")
    if not m.vowel_targets and any(r.between_contacts_min_share for c in table.classes
                                   for r in c.ranges.values()):
        common.info(args, f"{args.stage}: the between-contacts share is not judged: the "
                          "animation does not drive the vowels' AUs by name, so the head gives "
                          "no target aperture (see docs/articulation.md)")
    if args.json:
        data = m.to_json_dict()
        data["check"] = {"judged": len(judged), "departures": len(failed),
                         "judgements": [j.to_dict() for j in judged]}
        sys.stdout.write(json.dumps(data, indent=1) + "\n")
    else:
        for j in failed:
            print(f"{args.stage}: {j.describe()}")
        print(f"{args.stage}: {len(judged) - len(failed)} of {len(judged)} judgements met the "
              f"articulation table ({len(failed)} departures)")
    return 1 if failed else 0


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return common.run("measure", _body, args)
