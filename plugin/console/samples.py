"""Regenerate the committed sample shots under ROOT/shots from their committed inputs.

Every folder ROOT/shots/NAME holding a sample.json ("schema": "diviseme.Sample.2") is
one shot: sample.json holds a description and the shot's settings in the form of
diviseme.pipeline.ShotSettings ("diviseme.ShotSettings.1": source, method, fps, head,
mapping, living head ...), with paths relative to the shot folder. The shot is written as
NAME/shot.usda + NAME/shot.anim.usda, into ROOT or into --out (which must then hold the
head at the same relative place, e.g. a link). The layers hold no timestamps or absolute
paths, so regenerating an unchanged sample gives the same bytes;
tests/test_samples_current.py checks that the committed ones are current. `make samples`
runs `diviseme samples sample_stages`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, replace
from pathlib import Path

from ..errors import InputError
from ..pipeline import ShotSettings
from . import common

SCHEMA = "diviseme.Sample"
VERSION = 2
SHOT_FILE = "shot.usda"


@dataclass(frozen=True)
class Sample:
    """One sample shot: its folder and its settings (paths relative to the folder)."""

    name: str
    folder: Path
    settings: ShotSettings
    description: str = ""

    @property
    def input(self) -> Path:
        return self.folder / self.settings.source.path

    @property
    def method(self) -> str:
        return self.settings.method


def load_sample(folder: Path) -> Sample:
    """One sample.json, checked; paths in it are relative to its folder."""
    from ..datafiles import load_json
    from ..errors import DatabaseError

    where = folder / "sample.json"
    try:
        data = load_json(where, SCHEMA, versions=(VERSION,))
    except DatabaseError as exc:
        raise InputError(exc.message, exc.where) from None
    extra = sorted(set(data) - {"schema", "description", "settings"})
    if extra or not isinstance(data.get("settings"), dict):
        raise InputError(f'needs "settings" (a diviseme.ShotSettings object) and at most a '
                         f'"description"; unknown keys: {extra}', str(where))
    settings = ShotSettings.from_dict(data["settings"], str(where))
    if settings.source.kind != "phonemes" or settings.head is None:
        raise InputError("a sample's source is a phoneme file beside it and its head is "
                         "given (relative paths)", str(where))
    return Sample(folder.name, folder, settings, str(data.get("description", "")))


def find_samples(root: Path) -> list[Sample]:
    """Every sample under ``root/shots``, in name order."""
    shots = root / "shots"
    if not shots.is_dir():
        raise InputError("no shots/ folder here: give the sample_stages folder", str(root))
    return [load_sample(p.parent) for p in sorted(shots.glob("*/sample.json"))]


def placed(sample: Sample, out_folder: Path) -> ShotSettings:
    """The sample's settings with its paths made real: inputs in its folder, the head by
    its relative place from ``out_folder``."""
    s = sample.settings

    def beside(path):
        return str(sample.folder / path) if path else None

    h = s.living_head
    mapping = beside(s.mapping) if s.mapping and s.mapping.endswith(".json") else s.mapping
    head = replace(h, emotion_marks=beside(h.emotion_marks), emotion_set=beside(h.emotion_set),
                   motion_parameters=beside(h.motion_parameters))
    return replace(s, source=replace(s.source, path=beside(s.source.path)),
                   head=os.path.normpath(out_folder / s.head), audio=beside(s.audio),
                   database=beside(s.database), mapping=mapping, living_head=head)


def regenerate(sample: Sample, out_root: Path):
    """Write one sample's shot into ``out_root/shots/NAME``; returns its ShotPaths."""
    from ..pipeline import make_shot

    out_folder = out_root / "shots" / sample.name
    return make_shot(placed(sample, out_folder), out_folder / SHOT_FILE).paths


def build_parser():
    p = common.parser("samples", __doc__)
    p.add_argument("root", metavar="ROOT", help="the sample_stages folder")
    p.add_argument("--out", default=None, metavar="DIR",
                   help="write the shots under DIR/shots instead of ROOT/shots")
    p.add_argument("--only", action="append", default=None, metavar="NAME",
                   help="regenerate only this sample (repeatable)")
    p.add_argument("-q", "--quiet", action="store_true", help="no status lines on stderr")
    return p


def _body(args) -> int:
    root = Path(args.root)
    samples = find_samples(root)
    if args.only:
        unknown = sorted(set(args.only) - {s.name for s in samples})
        if unknown:
            raise InputError(f"no sample named {', '.join(unknown)}; samples: "
                             f"{', '.join(s.name for s in samples)}", str(root))
        samples = [s for s in samples if s.name in args.only]
    out_root = Path(args.out) if args.out else root
    for sample in samples:
        paths = regenerate(sample, out_root)
        common.info(args, f"{sample.name}: wrote {paths.shot} (frames {paths.start_frame}-"
                          f"{paths.end_frame}, {sample.method})")
    return 0


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return common.run("samples", _body, args)
