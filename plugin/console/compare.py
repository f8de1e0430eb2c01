"""Draw the di-viseme method and Cohen & Massaro's model side by side, with their costs.

Reads a phoneme file (any format `diviseme tracks` reads), generates the action-unit
tracks with both methods, and writes one picture: the phonemes and their viseme groups
along the top, then one lane per method with a curve per action unit (dots mark the
di-viseme landmarks). Prints each method's measured cost in microseconds per frame.

--motion adds the living head to the di-viseme tracks (the options of `diviseme generate`:
--emotion, --seed, --no-blinks ...) and draws two more lanes: its emotion, brow and blink
shapes, and the head's rotation (pitch, yaw, roll of the neck and head joints) in degrees.

examples:
  diviseme compare speech.TextGrid -o compare.png
  diviseme compare take3.lab --fps 23.976 --database my_character.json -o take3.png
  diviseme compare line.json --motion --emotion happy:0.5 --seed 7 -o living.png
"""

from __future__ import annotations

import json
import statistics
import time
from pathlib import Path

from ..database_file import load_database
from ..framerate import format_fps, parse_fps
from ..generator import generate
from ..phonemes import PAUSE
from ..visemes import default_viseme_table
from . import common
from .common import info, parser, read_input, run
from .shot_options import add_motion_options, living_head_from_args

NAME = "compare"
METHODS = (("diviseme", "di-viseme method (Breen, Bowers & Welsh)"),
           ("cohen-massaro", "Cohen & Massaro (1993) dominance model"))


def build_parser():
    p = parser(NAME, __doc__)
    p.add_argument("input", help="phoneme file: .TextGrid, .lab, .pho, .json ...")
    p.add_argument("-o", "--output", default="compare.png",
                   help="picture to write (.png, .svg or .pdf; default compare.png)")
    p.add_argument("--fps", default="24", help="frame rate: 24, 25, 30, 48, 60, 23.976, 29.97 or N/M")
    p.add_argument("--start-frame", type=int, default=1001, help="number of the first frame (1001)")
    p.add_argument("--database", default=None, help="di-viseme database (JSON or USD) to use")
    p.add_argument("--cm-parameters", default=None,
                   help="Cohen & Massaro parameters (a copy of data/cohen_massaro.json)")
    p.add_argument("--unknown", choices=["error", "rest"], default="error",
                   help="unknown phoneme symbols fail (default) or become rest")
    p.add_argument("--json", action="store_true", help="print the costs as JSON")
    p.add_argument("-q", "--quiet", action="store_true", help="no status lines on stderr")
    common.add_reader_options(p)
    add_motion_options(p, on_by_default=False)
    return p


def timed(fn, budget_s: float = 0.25, runs: tuple[int, int] = (3, 200)):
    """Run ``fn`` repeatedly (at least 3 times, about ``budget_s``); result and median seconds."""
    samples: list[float] = []
    started = time.perf_counter()
    result = None
    while len(samples) < runs[0] or (time.perf_counter() - started < budget_s
                                     and len(samples) < runs[1]):
        t0 = time.perf_counter()
        result = fn()
        samples.append(time.perf_counter() - t0)
    return result, statistics.median(samples), len(samples)


def compare(utterance, *, fps="24", start_frame=1001, database=None, cm_parameters=None):
    """Both methods' tracks and costs: a list of (method, label, tracks, seconds, runs)."""
    fps = parse_fps(fps)
    out = []
    for method, label in METHODS:
        params = cm_parameters if method == "cohen-massaro" else None
        tracks, seconds, runs = timed(lambda m=method, p=params: generate(
            utterance, method=m, fps=fps, start_frame=start_frame, database=database, parameters=p))
        out.append((method, label, tracks, seconds, runs))
    return out


def picture(results, utterance, output, title: str, motion=None):
    """Draw the lanes of ``results`` over the utterance's phonemes and write ``output``."""
    from ..plots import draw_lanes, save_figure

    table = default_viseme_table()
    groups, kinds = [], []
    for phone in utterance.phones:
        if phone.symbol == PAUSE:
            groups.append("")
            kinds.append("pause")
            continue
        group = table.group_of(phone.symbol)
        groups.append(">".join(table.target_groups(phone.symbol)) if group == "parts" else
                      "k g N h" if group == "context" else group)
        kinds.append("vowel" if table.is_target(phone.symbol) else "consonant")
    fig = draw_lanes([(label, tracks) for _, label, tracks, _, _ in results], utterance=utterance,
                     groups=groups, kinds=kinds, title=title, motion=motion)
    return save_figure(fig, output)


def body(args) -> int:
    from ..plots import picture_format

    picture_format(args.output)  # a bad extension fails before any work
    from ..pipeline import living_head_options

    motion = living_head_options(living_head_from_args(args))  # a misused option fails first
    utterance = read_input(args)
    database = load_database(args.database) if args.database else None
    cm = None
    if args.cm_parameters:
        from ..methods.cohen_massaro import load_parameters

        cm = load_parameters(args.cm_parameters)
    results = compare(utterance, fps=args.fps, start_frame=args.start_frame, database=database,
                      cm_parameters=cm)
    face = None
    if motion is not None:  # after the timing, so the costs stay the methods' own
        from ..motion.combine import animate

        face = animate(results[0][2], **motion)
    fps = parse_fps(args.fps)
    title = (f"{Path(args.input).name}: {len(utterance.phones)} phonemes, {utterance.end:.2f} s, "
             f"{format_fps(fps)} fps")
    written = picture(results, utterance, args.output, title, motion=face)
    costs = {method: {"us_per_frame": round(1e6 * s / max(len(t.times), 1), 3),
                      "frames": len(t.times), "ms_per_run": round(1e3 * s, 4), "runs": runs}
             for method, _, t, s, runs in results}
    if args.json:
        print(json.dumps(costs, indent=1))
    else:
        for method, c in costs.items():
            print(f"{method:<14} {c['us_per_frame']:>10.2f} us/frame  ({c['frames']} frames, "
                  f"{c['ms_per_run']:.3f} ms a run, median of {c['runs']})")
    info(args, f"diviseme {NAME}: wrote {written}")
    return 0


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return run(NAME, body, args)
