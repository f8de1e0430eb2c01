"""Align recorded dialogue to its transcript offline and write the USD shot.

Reads AUDIO (WAV of any common rate and width, mono or stereo; other formats through
ffmpeg), resamples it to 16 kHz with a polyphase filter and aligns the transcript to it
at phone level with PocketSphinx's US English model: words first, then phones. Words
missing from the CMU dictionary get pronunciations from eSpeak NG. The alignment's
confidence (the share of audio frames that fit their phones) is reported; audio that
does not match the transcript is refused rather than animated. The phones then go through
the same generator and writer as `diviseme generate`, with AUDIO referenced from the
shot. --save-alignment writes a Praat TextGrid an editor can correct and feed back
through `diviseme generate`.
"""

from __future__ import annotations

import sys
from pathlib import Path

from ..atomic import provisional
from ..errors import UsageError
from ..motion.options import add_motion_options, apply_motion
from . import common

EPILOG = """\
examples:
  diviseme sync take3.wav --transcript "He turned sharply." -o take3.usda
  diviseme sync take3.wav --transcript-file take3.txt --save-alignment take3.TextGrid -o take3.usda
  diviseme sync take3.wav --transcript-file take3.txt --head char.usda --mapping arkit -o take3.usda
"""


def build_parser():
    p = common.parser("sync", __doc__, EPILOG)
    p.add_argument("audio", metavar="AUDIO", help="the recorded line (WAV; MP3/FLAC via ffmpeg)")
    p.add_argument("--transcript", default=None, metavar="TEXT", help="the words spoken")
    p.add_argument("--transcript-file", default=None, metavar="FILE",
                   help="read the words spoken from a UTF-8 text file")
    p.add_argument("--save-alignment", default=None, metavar="OUT.TextGrid",
                   help="also write the alignment as a Praat TextGrid (phones and words tiers)")
    p.add_argument("--min-confidence", type=float, default=None, metavar="C",
                   help="refuse alignments below this confidence, 0-1 (default: 0.35)")
    common.add_writer_options(p)
    common.add_generator_options(p)
    add_motion_options(p)
    return p


def _body(args) -> int:
    from ..generator import generate
    from ..readers import write_textgrid
    from ..speech import alignment
    from ..speech.audio import read_audio
    from ..usd.shot import write_shot

    if not args.output:
        raise UsageError("-o SHOT is required")
    if args.min_confidence is not None:
        if not 0.0 <= args.min_confidence <= 1.0:
            raise UsageError(f"--min-confidence {args.min_confidence} must be between 0 and 1")
    transcript, source = common.read_text_arg(args.transcript, args.transcript_file, "transcript")
    audio = read_audio(args.audio)
    floor = alignment.MIN_CONFIDENCE if args.min_confidence is None else args.min_confidence
    result = alignment.align(audio, transcript, unknown=args.unknown, source=args.audio,
                             min_confidence=floor)
    for word, phones in result.added_words.items():
        common.info(args, f"not in the dictionary: {word!r}, pronounced {' '.join(phones)} "
                          "(from eSpeak NG)")
    for warning in result.warnings:
        common.info(args, f"warning: {warning}")
    tracks = generate(result.utterance, **common.generator_kwargs(args))
    tracks = apply_motion(tracks, args)
    shot = Path(args.output)
    grid = Path(args.save_alignment) if args.save_alignment else None
    if grid is not None and grid.suffix.lower() != ".textgrid":
        raise UsageError(f"--save-alignment {grid}: the file must end in .TextGrid")
    if grid is None:
        paths = write_shot(tracks, shot, head=args.head, layer=args.layer, audio=args.audio,
                           text=transcript.strip(), mapping=args.mapping,
                           camera=not args.no_camera, skel_root=args.skel_root)
    else:
        with provisional(grid):
            write_textgrid(result.utterance, grid)
            paths = write_shot(tracks, shot, head=args.head, layer=args.layer, audio=args.audio,
                               text=transcript.strip(), mapping=args.mapping,
                               camera=not args.no_camera, skel_root=args.skel_root)
        common.info(args, f"wrote the alignment to {grid}")
    common.info(args, f"aligned {len(result.words)} words over {audio.duration:.2f} s, "
                      f"confidence {result.confidence:.2f}")
    common.info(args, f"wrote {paths.anim} and {paths.shot}: frames {paths.start_frame}-"
                      f"{paths.end_frame} at {args.fps} fps")
    return 0


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return common.run("sync", _body, args)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
