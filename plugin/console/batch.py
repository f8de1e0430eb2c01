"""Build many lines of dialogue from a manifest: one shot folder a row, in parallel, resumable.

Reads MANIFEST (CSV or JSON; see docs/batch-on-a-farm.md), checks it whole (every
problem listed with its row number, nothing run when there is one), then builds each row
into OUTDIR/<id>/: the animation layer, the shot stage, the audio and, with --render, the
frames and the review movie. A row whose inputs and settings have not changed since its
last successful build is skipped; a killed batch resumes where it stopped. The end
summary and OUTDIR/report.json list every row; the exit code is 1 if any row failed.

Options --head, --method, --fps, --start-frame, --database, --mapping, --voice and
--unknown fill the settings a row leaves empty (a row's own value wins).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from ..errors import UsageError
from .common import parser, run

NAME = "batch"


def add_default_options(p) -> None:
    """--head, --method, ... : settings for rows that leave them empty (batch and farm)."""
    d = p.add_argument_group("defaults for rows that leave a setting empty")
    for name in ("head", "database", "mapping"):
        d.add_argument(f"--{name}", default=None)
    d.add_argument("--method", default=None, choices=["diviseme", "cohen-massaro"])
    d.add_argument("--fps", default=None)
    d.add_argument("--start-frame", default=None)
    d.add_argument("--voice", default=None)
    d.add_argument("--unknown", default=None, choices=["error", "rest"])


def build_parser():
    p = parser(NAME, __doc__)
    p.add_argument("manifest", help="the manifest: .csv, or .json")
    p.add_argument("-o", "--output", required=True, metavar="OUTDIR", help="folder of row folders")
    p.add_argument("--jobs", "-j", type=int, default=None,
                   help="worker processes (default and 0: every core)")
    p.add_argument("--render", action="store_true", help="render frames and a review movie a row")
    p.add_argument("--frames", default=None,
                   help="frames to render, e.g. 1001-1024 (default: each shot's own range)")
    p.add_argument("--resolution", default=None, help="render WIDTHxHEIGHT (diviseme render's default)")
    p.add_argument("--quality", choices=["draft", "review", "final"], default=None,
                   help="render quality preset (samples and denoising); --spp overrides its "
                        "samples")
    p.add_argument("--spp", type=int, default=None, help="render samples per pixel")
    p.add_argument("--threads", type=int, default=None,
                   help="render threads a row (default: every core); 1: a repeat render is far "
                        "less likely to draw another noise pattern under heavy load")
    p.add_argument("--validate", action="store_true", help="check each shot stage; errors fail the row")
    p.add_argument("--dry-run", action="store_true", help="list what would run and what is skipped")
    p.add_argument("--force", action="store_true", help="rebuild every row, current or not")
    p.add_argument("--shard", default=None, metavar="I/K",
                   help="build only every K-th row starting at the I-th (for farm tasks)")
    p.add_argument("--log-json", action="store_true", help="progress as JSON lines on stderr")
    p.add_argument("--quiet", "-q", action="store_true", help="only failures and the totals")
    add_default_options(p)
    return p


def row_defaults(args) -> dict:
    """Command-line defaults; paths are taken from where the command runs, not the manifest."""
    out = {"method": args.method, "fps": args.fps, "start_frame": args.start_frame,
           "voice": args.voice, "unknown": args.unknown}
    for name in ("head", "database"):
        value = getattr(args, name)
        out[name] = str(Path(value).resolve()) if value else None
    mapping = args.mapping
    if mapping and Path(mapping).exists():
        mapping = str(Path(mapping).resolve())
    out["mapping"] = mapping
    return out


def default_args(defaults: dict) -> list[str]:
    """The same defaults as command-line arguments (for the farm's generate step)."""
    out = []
    for key, value in defaults.items():
        if value is not None:
            out += [f"--{key.replace('_', '-')}", str(value)]
    return out


def parse_shard(text: str | None) -> tuple[int, int] | None:
    if text is None:
        return None
    try:
        index, count = (int(x) for x in text.split("/"))
    except ValueError:
        index = count = 0
    if not 1 <= index <= count:
        raise UsageError(f"--shard {text!r}: use I/K with 1 <= I <= K, e.g. 2/8")
    return index, count


def body(args) -> int:
    from ..batch.manifest import read_manifest
    from ..batch.progress import Progress
    from ..batch.row import Options
    from ..batch.runner import plan, run_batch, select
    from ..framerate import parse_frame_range
    from .render import check_size

    if args.jobs is not None and args.jobs < 0:
        raise UsageError("--jobs must be 0 (every core) or more")
    if args.frames is not None:
        if not args.render:
            raise UsageError("--frames needs --render")
        parse_frame_range(args.frames)
    shard = parse_shard(args.shard)
    manifest = read_manifest(args.manifest, row_defaults(args))
    if (args.resolution or args.spp is not None or args.quality or args.threads) \
            and not args.render:
        raise UsageError("--resolution, --spp, --quality and --threads need --render")
    if args.threads is not None and args.threads < 1:
        raise UsageError(f"--threads must be 1 or more, not {args.threads}")
    check_size(args.resolution, args.spp)
    options = Options(render=args.render, frames=args.frames, validate=args.validate,
                      resolution=args.resolution, spp=args.spp, quality=args.quality,
                      threads=args.threads)
    outdir = Path(args.output).resolve()
    if args.dry_run:
        return _dry_run(plan(select(manifest, shard), outdir, options, args.force), args)
    mode = "json" if args.log_json else ("quiet" if args.quiet else "auto")
    report = run_batch(manifest, outdir, options, jobs=args.jobs or None, shard=shard, force=args.force,
                       progress=Progress(sys.stderr, mode))
    if not args.log_json:
        _summary(report, args.quiet)
    return 1 if report.failed else 0


def _dry_run(jobs, args) -> int:
    for job in jobs:
        action = "run" if job.runs else "skip"
        if args.log_json:
            print(json.dumps({"id": job.row.id, "row": job.row.number, "action": action,
                              "reason": job.reason or "current", "hash": job.hash}))
        else:
            print(f"{action:<4}  {job.row.id:<32} {job.reason or 'current'}")
    if not args.log_json:
        runs = sum(1 for j in jobs if j.runs)
        print(f"{len(jobs)} rows: {runs} would run, {len(jobs) - runs} current (skipped)")
    return 0


def _summary(report, quiet: bool) -> None:
    for r in report.rows:
        if quiet and r["status"] != "failed":
            continue
        tail = f"  {r['error']}" if r["error"] else ""
        print(f"{r['status']:<8} {r['id']:<32} {r['seconds']:7.2f}s{tail}")
    print(f"{len(report.rows)} rows: {report.count('ok')} built, {report.count('skipped')} "
          f"skipped, {report.failed} failed ({report.seconds:.1f}s); report: {report.path}")


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return run(NAME, body, args)
