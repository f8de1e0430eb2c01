"""Align recorded dialogue to its transcript offline and write the USD shot.

Reads AUDIO (WAV of any common rate and width, mono or stereo; other formats through
ffmpeg), resamples it to 16 kHz with a polyphase filter and aligns the transcript to it
at phone level with PocketSphinx's US English model: words first, then phones. Words
missing from the CMU dictionary get pronunciations from eSpeak NG. The alignment's
confidence (the share of audio frames that fit their phones) is reported; audio that
does not match the transcript is refused rather than animated. The phones then go through
the same generator and writer as `diviseme generate`, with AUDIO referenced from the
shot. --save-alignment writes a Praat TextGrid an editor can correct and feed back
through `diviseme generate`. Without a transcript the phones are recognised from the audio
(PocketSphinx's phone loop with a phone bigram) and audio that is not speech is refused.

--language LANG aligns a take in any language eSpeak NG speaks (`diviseme say
--list-voices`): eSpeak NG reads the transcript in LANG, its phoneme timing known, and
dynamic time warping on MFCC frames carries each phone boundary of that reading onto the
take. English (en, en-us, ...) keeps PocketSphinx.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from ..errors import UsageError
from . import common
from .shot_options import add_motion_options, settings_from_args

EPILOG = """\
examples:
  diviseme sync take3.wav --transcript "He turned sharply." -o take3.usda
  diviseme sync take3.wav --save-alignment take3.TextGrid -o take3.usda   (no transcript)
  diviseme sync take3.wav --transcript-file take3.txt --save-alignment take3.TextGrid -o take3.usda
  diviseme sync take3.wav --transcript-file take3.txt --head char.usda --mapping arkit -o take3.usda
  diviseme sync prise3.wav --language de --transcript-file prise3.txt -o prise3.usda
"""


def build_parser():
    p = common.parser("sync", __doc__, EPILOG)
    p.add_argument("recording", metavar="AUDIO", help="the recorded line (WAV; MP3/FLAC via ffmpeg)")
    p.add_argument("--transcript", default=None, metavar="TEXT",
                   help="the words spoken (without a transcript the phones are recognised "
                        "from the audio)")
    p.add_argument("--transcript-file", default=None, metavar="FILE",
                   help="read the words spoken from a UTF-8 text file")
    p.add_argument("--save-alignment", default=None, metavar="OUT.TextGrid",
                   help="also write the alignment as a Praat TextGrid (phones and words tiers)")
    p.add_argument("--min-confidence", type=float, default=None, metavar="C",
                   help="refuse alignments below this confidence, 0-1 (default: 0.35; without "
                        "a transcript 0.5, the share of sounding audio heard as phones)")
    p.add_argument("--language", default=None, metavar="LANG",
                   help="the take's eSpeak NG language (fr, de, es, ...: diviseme say "
                        "--list-voices); not English: aligned by DTW against eSpeak NG's "
                        "reading of the transcript (default: English, PocketSphinx)")
    common.add_writer_options(p)
    common.add_generator_options(p)
    add_motion_options(p)
    return p


def _body(args) -> int:
    from ..phonemes import PAUSE
    from ..pipeline import Source, make_shot

    output, add_to = common.shot_target(args)
    if not output:
        raise UsageError("-o SHOT (or --add-to SHOT) is required")
    transcript = None  # none given: the phones are recognised from the audio
    if args.transcript is not None or args.transcript_file is not None:
        transcript, _ = common.read_text_arg(args.transcript, args.transcript_file, "transcript")
    source = Source("audio", args.recording, transcript, unknown=args.unknown,
                    min_confidence=args.min_confidence, language=args.language)
    settings = settings_from_args(args, source)
    started = time.perf_counter()
    made = make_shot(settings, Path(output), layer=args.layer, add_to=add_to,
                     alignment_file=args.save_alignment, log=common.logger(args))
    paths, result = made.paths, made.spoken.alignment
    if made.alignment_file is not None:
        common.info(args, f"wrote the alignment to {made.alignment_file}")
    if transcript is None:
        heard = sum(p.symbol != PAUSE for p in result.utterance.phones)
        common.info(args, f"recognised {heard} phones in {made.spoken.audio.duration:.2f} s of "
                          f"audio (no transcript), confidence {result.confidence:.2f}, in "
                          f"{time.perf_counter() - started:.2f} s")
    else:
        common.info(args, f"aligned {len(result.words)} words to {made.spoken.audio.duration:.2f} s "
                          f"of audio, confidence {result.confidence:.2f}, in "
                          f"{time.perf_counter() - started:.2f} s")
    common.info(args, f"wrote {paths.anim} and {paths.shot}: frames {paths.start_frame}-"
                      f"{paths.end_frame} at {args.fps} fps")
    return 0


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return common.run("sync", _body, args)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
