"""OpenJD job templates for a manifest: generate the layers, render frame chunks, assemble movies."""

from __future__ import annotations

import os
from pathlib import Path

from ..errors import InputError
from ..framerate import parse_frame_range
from .manifest import Manifest
from .row import frame_range, generate_hash, read_record

SPEC = "jobtemplate-2023-09"
#: diviseme render's own defaults, the Resolution and Spp parameters' when none is given
DEFAULT_RESOLUTION = "640x480"
#: the Quality parameter's values: render's presets, and none for no preset
QUALITIES = ("none", "draft", "review", "final")
#: OpenJD refuses a list-form task parameter range longer than this
MAX_RANGE = 1024


def frame_text(frames: list[int]) -> str:
    """Farm syntax for sorted frames, as compact as fileseq writes it: '1001-1024',
    '1001-1047x2', '1-2,5'."""
    import fileseq

    return fileseq.FrameSet(frames).frange


def chunks(frames: list[int], size: int) -> list[str]:
    return [frame_text(frames[i:i + size]) for i in range(0, len(frames), size)]


def row_frames(row, outdir: Path | None) -> tuple[int, int]:
    """A row's first and last frame: from its published record when that is current (no
    synthesis, alignment or generator runs), else from its source alone."""
    if outdir is not None:
        record = read_record(Path(outdir) / row.id)
        if record is not None and record.get("hash") == generate_hash(row, Path(outdir)) \
                and isinstance(record.get("frames"), list) and len(record["frames"]) == 2:
            first, last = record["frames"]
            return int(first), int(last)
    return frame_range(row)


def render_tasks(manifest: Manifest, frames: str | None, chunk: int,
                 outdir: Path | None = None) -> list[tuple[str, str]]:
    """(row id, frame chunk) pairs; each row's own range unless ``frames`` names one for all.

    Frames outside a shot are refused now, naming the shot and its range, rather than
    failing on the farm at the first task past its end.
    """
    if chunk < 1:
        raise InputError(f"--chunk {chunk}: a chunk holds 1 frame or more")
    fixed = parse_frame_range(frames) if frames else None
    tasks = []
    for row in manifest.rows:
        first, last = row_frames(row, outdir)
        if fixed is None:
            own = list(range(first, last + 1))
        else:
            outside = [f for f in fixed if not first <= f <= last]
            if outside:
                raise InputError(f"--frames {frames}: shot {row.id} runs {first}-{last}, and "
                                 f"{len(outside)} of the frames fall outside it (first "
                                 f"{outside[0]}); give frames within every shot, or leave "
                                 "--frames out for each shot's own range",
                                 f"{manifest.path} {row.where}")
            own = fixed
        tasks.extend((row.id, text) for text in chunks(own, chunk))
    return tasks


def range_expression(frames: list[int]) -> str:
    """OpenJD's INT range expression of sorted frames: '1001-1024', '1001-1047:2', '1-2,5'."""
    return frame_text(frames).replace("x", ":")  # OpenJD steps a range with ':'


def _ui(control: str, label: str, **more) -> dict:
    """A job parameter's userInterface hint (how a submitter shows it)."""
    return {"userInterface": {"control": control, "label": label, **more}}


def _path_param(name: str, kind: str, flow: str, path: Path, folder: Path, text: str) -> dict:
    """A PATH job parameter; its default only where OpenJD allows one.

    OpenJD joins a default to the template's folder and refuses one that walks up out of
    it, so a path elsewhere has no default and is given at submission (-p Name=PATH).
    """
    param = {"name": name, "type": "PATH", "objectType": kind, "dataFlow": flow}
    rel = os.path.relpath(Path(path).resolve(), folder).replace(os.sep, "/")
    if rel != ".." and not rel.startswith("../"):
        param["default"] = rel
    param["description"] = text
    return param


def _action(args: list[str]) -> dict:
    return {"actions": {"onRun": {"command": "{{Param.Diviseme}}", "args": args}}}


def _split(items: list, size: int = MAX_RANGE) -> list[list]:
    return [items[i:i + size] for i in range(0, len(items), size)] or [[]]


def _named(base: str, count: int, index: int) -> str:
    return base if count == 1 else f"{base}-{index + 1}"


def job_template(manifest: Manifest, template_path: Path, outdir: Path, *, render: bool = False,
                 frames: str | None = None, chunk: int = 10, generate_tasks: int = 1,
                 batch_args: list[str] | None = None, render_args: list[str] | None = None,
                 resolution: str | None = None, spp: int | None = None,
                 quality: str | None = None) -> dict:
    """The job template as a dict, ready for YAML; PATH defaults relative to the template.

    Resolution, Quality, Spp, OutDir (and, with ``frames``, Frames) are job parameters with
    userInterface hints, so they can be changed at submission. With ``frames`` the render
    step's Frame is an INT task parameter over the range expression {{Param.Frames}}, one
    frame a task; without it each shot's own range is chunked now.
    """
    folder = Path(template_path).resolve().parent
    out = "{{Param.OutDir}}"
    shot = f"{out}/{{{{Task.Param.Shot}}}}"
    manifest_param = _path_param("Manifest", "FILE", "IN", manifest.path, folder,
                                 "the batch manifest (CSV or JSON)")
    manifest_param.update(_ui("CHOOSE_INPUT_FILE", "Manifest", fileFilters=[
        {"label": "Batch manifests", "patterns": ["*.csv", "*.json"]}]))
    outdir_param = _path_param("OutDir", "DIRECTORY", "OUT", outdir, folder,
                               "the batch output folder: one folder a row")
    outdir_param.update(_ui("CHOOSE_DIRECTORY", "Output folder"))
    params = [
        manifest_param,
        outdir_param,
        {"name": "Diviseme", "type": "STRING", "default": "diviseme",
         "description": "the diviseme command on the workers (a wrapper script works too)",
         **_ui("LINE_EDIT", "diviseme command")},
        {"name": "Jobs", "type": "INT", "default": 0, "minValue": 0,
         "description": "worker processes for the generate step (0: every core)",
         **_ui("SPIN_BOX", "Generate processes")},
    ]
    generate_args = ["batch", "{{Param.Manifest}}", "-o", out, "--jobs", "{{Param.Jobs}}",
                     *(batch_args or [])]
    generate = {"name": "generate", "description": "build every row's USD layers and audio"}
    if generate_tasks > 1:
        generate["parameterSpace"] = {"taskParameterDefinitions": [
            {"name": "Shard", "type": "INT", "range": f"1-{generate_tasks}"}]}
        generate_args += ["--shard", f"{{{{Task.Param.Shard}}}}/{generate_tasks}"]
    generate["script"] = _action(generate_args)
    steps = [generate]
    if render:
        params += [
            {"name": "Resolution", "type": "STRING", "default": resolution or DEFAULT_RESOLUTION,
             "minLength": 3, "description": "render WIDTHxHEIGHT",
             **_ui("LINE_EDIT", "Resolution (WIDTHxHEIGHT)")},
            {"name": "Quality", "type": "STRING", "default": quality or "none",
             "allowedValues": list(QUALITIES),
             "description": "render quality preset (render/quality.json): samples and "
                            "denoising; none: 64 spp undenoised unless Spp says",
             **_ui("DROPDOWN_LIST", "Quality preset")},
            # OpenJD has no optional parameter, so 0 stands for "not given": the preset's
            {"name": "Spp", "type": "INT", "default": int(spp or 0), "minValue": 0,
             "description": "render samples per pixel; 0: the quality preset's (64 with none)",
             **_ui("SPIN_BOX", "Samples per pixel (0: the preset's)")},
        ]
        size = ["--resolution", "{{Param.Resolution}}", "--quality", "{{Param.Quality}}",
                "--spp", "{{Param.Spp}}"]
        pairs = render_tasks(manifest, frames, chunk, outdir)
        if frames:
            params.append({"name": "Frames", "type": "STRING",
                           "default": range_expression(parse_frame_range(frames)),
                           "description": "frames of every shot, an OpenJD range expression "
                                          "(1001-1100, 1001-1100:2, 1001,1005)",
                           **_ui("LINE_EDIT", "Frames")})
            spaces = [{"taskParameterDefinitions": [
                {"name": "Shot", "type": "STRING", "range": group},
                {"name": "Frame", "type": "INT", "range": "{{Param.Frames}}"}],
                "combination": "Shot * Frame"}
                for group in _split([row.id for row in manifest.rows])]
            task_frames = "{{Task.Param.Frame}}"
        else:
            spaces = [{"taskParameterDefinitions": [
                {"name": "Shot", "type": "STRING", "range": [s for s, _ in group]},
                {"name": "Frames", "type": "STRING", "range": [f for _, f in group]}],
                "combination": "(Shot, Frames)"} for group in _split(pairs)]
            task_frames = "{{Task.Param.Frames}}"
        render_names = [_named("render", len(spaces), i) for i in range(len(spaces))]
        for name, space in zip(render_names, spaces):
            steps.append({
                "name": name,
                "description": "render a chunk of one shot's frames",
                "dependencies": [{"dependsOn": "generate"}],
                "parameterSpace": space,
                "script": _action(["render", f"{shot}/shot.usda", "-o", f"{shot}/renders",
                                   "--frames", task_frames, "--quiet", *size,
                                   *(render_args or [])]),
            })
        ids = _split([row.id for row in manifest.rows])
        for i, group in enumerate(ids):
            steps.append({
                "name": _named("assemble", len(ids), i),
                "description": "assemble one shot's frames into its review movie",
                "dependencies": [{"dependsOn": name} for name in render_names],
                "parameterSpace": {"taskParameterDefinitions": [
                    {"name": "Shot", "type": "STRING", "range": group}]},
                "script": _action(["preview", f"{shot}/renders", "-o", f"{shot}/review"]),
            })
    return {
        "specificationVersion": SPEC,
        "name": f"diviseme batch {manifest.path.parent.name}/{manifest.path.name}",
        "description": f"diviseme batch of {len(manifest.rows)} rows from {manifest.path.name}",
        "parameterDefinitions": params,
        "steps": steps,
    }


def template_yaml(template: dict) -> str:
    import yaml

    head = "# OpenJD job template written by 'diviseme farm openjd'; run locally with:\n" \
           "#   openjd run THIS_FILE --step <last step> --run-dependencies\n"
    return head + yaml.safe_dump(template, sort_keys=False, width=100, allow_unicode=True)


def job_bundle(template: dict, folder: Path, values: dict[str, str],
               inputs: list[Path], outputs: list[Path]) -> list[Path]:
    """A Deadline Cloud job bundle in ``folder``: template.yaml, parameter_values.yaml
    (``values`` for the job's parameters) and asset_references.yaml (what the job reads
    and writes), each written atomically."""
    import yaml

    from ..atomic import write_text

    folder = Path(folder)
    files = {
        "template.yaml": template_yaml(template),
        "parameter_values.yaml": yaml.safe_dump({"parameterValues": [
            {"name": k, "value": v} for k, v in values.items()]}, sort_keys=False),
        "asset_references.yaml": yaml.safe_dump({"assetReferences": {
            "inputs": {"filenames": sorted({str(p) for p in inputs if p.is_file()}),
                       "directories": sorted({str(p) for p in inputs if p.is_dir()})},
            "outputs": {"directories": [str(p) for p in outputs]},
            "referencedPaths": []}}, sort_keys=False),
    }
    return [write_text(folder / name, text) for name, text in files.items()]
