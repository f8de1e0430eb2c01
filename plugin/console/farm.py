"""Write render-farm jobs for a batch manifest: an OpenJD job template (AWS Deadline Cloud).

diviseme farm openjd MANIFEST -o job.template.yaml|--bundle DIR [--render] [--chunk N] [--frames RANGE]

The job has the steps generate (diviseme batch: every row's layers), then with --render
render (one task a chunk of a shot's frames, each calling 'diviseme render shot.usda
--frames CHUNK') and assemble (diviseme preview: one review movie a shot), each
depending on the one before. Run it locally with
'openjd run job.template.yaml --step assemble --run-dependencies'. Without --frames each
shot's frame range is worked out now, from its inputs, exactly as the batch will; a
--frames range outside a shot is refused now. OutDir, Resolution, Spp and Frames are job
parameters (-p Name=VALUE at submission). --bundle DIR writes a Deadline Cloud job bundle.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import UsageError
from .batch import add_default_options, default_args, row_defaults
from .common import info, parser, run

NAME = "farm"


def build_parser():
    p = parser(NAME, __doc__)
    p.add_argument("engine", choices=["openjd"], help="the job format (openjd)")
    p.add_argument("manifest", help="the batch manifest (.csv or .json)")
    target = p.add_mutually_exclusive_group(required=True)
    target.add_argument("-o", "--output", help="the job template to write (.yaml)")
    target.add_argument("--bundle", metavar="DIR",
                        help="write a Deadline Cloud job bundle in DIR: template.yaml, "
                             "parameter_values.yaml, asset_references.yaml")
    p.add_argument("--outdir", default=None,
                   help="the batch output folder the job writes (default: 'batch' beside the "
                        "template); a job parameter, so it can be changed at submission")
    p.add_argument("--render", action="store_true", help="add the render and assemble steps")
    p.add_argument("--chunk", type=int, default=10, help="frames a render task (10)")
    p.add_argument("--frames", default=None,
                   help="frames to render for every shot (default: each shot's own range)")
    p.add_argument("--resolution", default=None, help="render WIDTHxHEIGHT (diviseme render's default)")
    p.add_argument("--spp", type=int, default=None,
                   help="render samples per pixel (default: the quality preset's); the Spp job "
                        "parameter, 0 there meaning the preset's")
    p.add_argument("--quality", choices=["none", "draft", "review", "final"], default=None,
                   help="render quality preset, the Quality job parameter (default: none, "
                        "64 spp undenoised as diviseme render --quality none)")
    p.add_argument("--generate-tasks", type=int, default=1,
                   help="split the generate step into this many tasks (--shard I/K)")
    p.add_argument("--validate", action="store_true", help="validate each shot in the generate step")
    p.add_argument("--quiet", "-q", action="store_true")
    add_default_options(p)
    return p


def body(args) -> int:
    from ..atomic import write_text
    from ..batch.manifest import read_manifest
    from ..batch.openjd import job_template, template_yaml
    from .render import check_size

    if args.chunk < 1:
        raise UsageError("--chunk must be 1 or more")
    if args.generate_tasks < 1:
        raise UsageError("--generate-tasks must be 1 or more")
    if args.frames and not args.render:
        raise UsageError("--frames needs --render")
    check_size(args.resolution, args.spp)
    out = Path(args.bundle) / "template.yaml" if args.bundle else Path(args.output)
    defaults = row_defaults(args)
    manifest = read_manifest(args.manifest, defaults)
    outdir = Path(args.outdir).resolve() if args.outdir else out.resolve().parent / "batch"
    extra = default_args(defaults) + (["--validate"] if args.validate else [])
    template = job_template(manifest, out, outdir, render=args.render, frames=args.frames,
                            chunk=args.chunk, generate_tasks=args.generate_tasks, batch_args=extra,
                            resolution=args.resolution, spp=args.spp, quality=args.quality)
    if args.bundle:
        from ..batch.openjd import job_bundle

        values = {"Manifest": str(manifest.path.resolve()), "OutDir": str(outdir)}
        inputs = [manifest.path.resolve(), *_row_inputs(manifest)]
        job_bundle(template, Path(args.bundle), values, inputs, [outdir])
    else:
        write_text(out, template_yaml(template))
    tasks = sum(_task_count(s) for s in template["steps"])
    info(args, f"wrote {args.bundle or out}: {len(template['steps'])} steps, {tasks} tasks, "
               f"{len(manifest.rows)} rows")
    return 0


def _row_inputs(manifest) -> list[Path]:
    """The files the rows read (sources, heads, audio, data files), for asset references."""
    found = []
    for row in manifest.rows:
        settings = row.settings()
        for path in (settings.source.path, settings.head, settings.audio, settings.database):
            if path and Path(path).exists():
                found.append(Path(path).resolve())
    return found


def _task_count(step: dict) -> int:
    space = step.get("parameterSpace")
    if not space:
        return 1
    first = space["taskParameterDefinitions"][0]["range"]
    if isinstance(first, list):
        return len(first)
    low, _, high = str(first).partition("-")
    return int(high or low) - int(low) + 1


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return run(NAME, body, args)
