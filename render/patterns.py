"""Where frames go: ``-o`` as a folder (``<shot>.<frame>.exr`` in it) or a frame pattern
(``say.####.exr``, ``say.%04d.exr``, ``say.@@@@.exr``), read by fileseq."""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path

from diviseme.errors import UsageError

PADDING = 4  # digits of a frame number in a folder's <shot>.<frame>.exr
#: what makes -o a pattern rather than a folder: a frame token, or a file name ending .exr
_TOKEN = re.compile(r"#|@|%0?\d*d|\$F\d*", re.IGNORECASE)


@dataclass(frozen=True)
class FramePattern:
    """``folder/<head><frame, zero-padded to padding><tail>``."""

    folder: Path
    head: str
    padding: int
    tail: str

    def path(self, frame: int) -> Path:
        return self.folder / f"{self.head}{int(frame):0{self.padding}d}{self.tail}"

    @property
    def text(self) -> str:
        """The pattern as Nuke and OIIO write it, one ``#`` a digit."""
        return (self.folder / f"{self.head}{'#' * self.padding}{self.tail}").as_posix()


def is_pattern(output: str | os.PathLike) -> bool:
    name = Path(output).name
    return bool(_TOKEN.search(name)) or name.lower().endswith(".exr")


def output_pattern(output: str | os.PathLike, shot: str) -> FramePattern:
    """The frames' pattern for ``-o``: a folder gives ``<shot>.####.exr`` inside it."""
    output = str(output)
    if not is_pattern(output):
        return FramePattern(Path(output), f"{shot}.", PADDING, ".exr")
    import fileseq

    path = Path(output)
    valid = (f"give a frame token before .exr, e.g. -o {(path.parent / 'name.####.exr').as_posix()}"
             f" (or name.%04d.exr, name.@@@@.exr), or a folder")
    try:  # one '#' a digit, as Nuke, Houdini and OIIO read them
        seq = fileseq.FileSequence(path.name, pad_style=fileseq.PAD_STYLE_HASH1)
    except fileseq.ParseException:
        raise UsageError(f"-o {output}: cannot read as a frame pattern; {valid}") from None
    if not seq.padding():
        raise UsageError(f"-o {output}: a file name needs a frame token; {valid}")
    if seq.frameRange():
        raise UsageError(f"-o {output}: the pattern names frames ({seq.frameRange()}); the "
                         f"frames come from --frames, so {valid}")
    if not seq.extension().lower().endswith(".exr"):
        raise UsageError(f"-o {output}: frames are OpenEXR files; end the pattern with .exr, "
                         f"e.g. {seq.basename()}{seq.padding()}.exr")
    if seq.dirname() and seq.dirname() not in ("./", ""):
        raise UsageError(f"-o {output}: cannot read as a frame pattern; {valid}")
    return FramePattern(path.parent, seq.basename(), max(1, seq.zfill()), seq.extension())
