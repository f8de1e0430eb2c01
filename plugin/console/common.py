"""What every sub-command shares: argument parsing, error reporting, output files."""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import sys
import traceback
from collections.abc import Callable

from ..bounds import float_arg, int_arg, start_frame_arg
from ..errors import DivisemeError, SystemFailure


class _Parser(argparse.ArgumentParser):
    """argparse with its errors on one line (exit 2, argparse's code for a usage error)."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


HELP = ("-h", "--help")


def wants_help(argv: list[str]) -> bool:
    """Whether ``-h``/``--help`` is among a command's own arguments (before any ``--``); it wins
    over every other argument, so help shows even where those are wrong or incomplete."""
    head = argv[:argv.index("--")] if "--" in argv else argv
    return any(a in HELP for a in head)


def parser(name: str, doc: str | None, epilog: str | None = None) -> argparse.ArgumentParser:
    """An argparse parser whose description is the command module's docstring."""
    text = (doc or "").strip()
    p = _Parser(
        prog=f"diviseme {name}",
        description=text,
        epilog=epilog,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--debug", action="store_true", help="show a traceback on errors")
    p.register("type", int, int_arg)  # every type=int and type=float option parses strictly
    p.register("type", float, float_arg)
    return p


def run(name: str, body: Callable[[argparse.Namespace], int | None], args: argparse.Namespace) -> int:
    """Run a command body; turn every failure it can name into one line on stderr and exit code 1.

    SIGINT and SIGTERM are handled from here on (diviseme.interrupts): the first stops the
    work at its next safe point with one line and 130 or 143, a second at once. USD's own
    diagnostics are held back: folded into the error line, summed up in one line after a
    run that succeeded, and shown in full only with --debug.
    """
    from .. import interrupts

    interrupts.install(lambda signum, status: _stopped(name, signum, status, at_once=True))
    try:
        return _run(name, body, args)
    finally:
        interrupts.uninstall()


def _run(name: str, body, args: argparse.Namespace) -> int:
    from ..interrupts import Interrupted
    from ..usd.diagnostics import held_diagnostics

    debug = getattr(args, "debug", False)
    with held_diagnostics(show=debug) as usd:
        try:
            code = int(body(args) or 0)
        except DivisemeError as exc:
            return _fail(name, str(exc), debug)
        except BrokenPipeError:  # the reader of stdout stopped early (| head): it has what it wanted
            stdout_closed()
            return 0
        except OSError as exc:
            return _fail(name, str(SystemFailure.from_os_error(exc)), debug)
        except Interrupted as exc:
            if debug:
                traceback.print_exc()
            _stopped(name, exc.signum, exc.status)
            return exc.exit_code
        except KeyboardInterrupt:  # handlers not installed: off the main thread
            _stopped(name, signal.SIGINT, "")
            return 130
        except Exception as exc:
            if exc.__class__.__name__ != "ErrorException":  # pxr.Tf.ErrorException
                raise
            from ..usd.open_stage import tf_reason

            return _fail(name, f"USD: {tf_reason(exc)}", debug)
    line = usd.summary()
    if line and not debug:
        print(f"diviseme {name}: {line} (--debug shows them all)", file=sys.stderr)
    return code


def _stopped(name: str, signum: int, status: str, at_once: bool = False) -> None:
    """The one line an interrupt ends a command with (exit codes: README, Exit codes)."""
    from ..interrupts import signal_name

    how = f"stopped at once by a second {signal_name(signum)}" if at_once else \
        f"interrupted by {signal_name(signum)}"
    said = f" {status}" if status and not status.startswith(";") else status
    message = f"diviseme {name}: {how}{said or ''}; no file is left half-written"
    with contextlib.suppress(OSError, ValueError):
        sys.stderr.write(message + "\n")
        sys.stderr.flush()


def _fail(name: str, message: str, debug: bool) -> int:
    if debug:
        traceback.print_exc()
    print(f"diviseme {name}: error: {message}", file=sys.stderr)
    return 1


def info(args: argparse.Namespace, message: str) -> None:
    """A progress or status line on stderr, silenced by --quiet."""
    if not getattr(args, "quiet", False):
        print(message, file=sys.stderr)


def logger(args: argparse.Namespace):
    """The log callback a command gives the library: info lines on stderr unless --quiet."""
    return lambda message: info(args, message)


def add_generator_options(p: argparse.ArgumentParser) -> None:
    """Options shared by every command that runs the generator (tracks, generate, say, sync)."""
    g = p.add_argument_group("generator")
    g.add_argument("--method", choices=["diviseme", "cohen-massaro"], default="diviseme",
                   help="di-viseme method of the paper (default) or Cohen & Massaro's dominance model")
    g.add_argument("--fps", default="24",
                   help="frame rate: 24, 25, 30, 48, 60, 23.976, 29.97 or a ratio like 30000/1001")
    g.add_argument("--start-frame", type=start_frame_arg, default=1001,
                   help="number of the first frame (1001; within USD's 32-bit int range)")
    g.add_argument("--database", default=None,
                   help="di-viseme database: a JSON data file or a USD file with a DivisemeDatabase prim")
    g.add_argument("--no-reduction", action="store_true",
                   help="the paper's unreduced vowel degrees: no stress or function-word reduction")
    g.add_argument("--no-dynamics", action="store_true",
                   help="the paper's linear cross-fade between landmarks: no anticipated rounding, "
                        "no smoothing of the lips in time (data/dynamics.json)")
    g.add_argument("--unknown", choices=["error", "rest"], default="error",
                   help="unknown phoneme symbols fail (default) or become rest")


def add_writer_options(p: argparse.ArgumentParser, *, output_required: bool = False) -> None:
    """Options of the shot writer shared by generate, say and sync."""
    target = p.add_mutually_exclusive_group(required=output_required)
    target.add_argument("-o", "--output", metavar="SHOT",
                        help="the shot stage to write (.usda, .usdc or .usd)")
    target.add_argument("--add-to", metavar="SHOT", default=None,
                        help="add this character to an existing shot stage (two characters "
                             "in one shot; give each its own --prim-path)")
    p.add_argument("--prim-path", default=None, metavar="PATH",
                   help="where the head is placed in the shot (default /World/<head's name>)")
    p.add_argument("--keys", choices=["frames", "landmarks"], default="frames",
                   help="blendShapeWeights: one sample a frame (default), or keys at the "
                        "landmark times that an animator can edit and re-time")
    p.add_argument("--copy-head", action="store_true",
                   help="copy the head's folder beside the shot and reference the copy")
    p.add_argument("--head", default=None, metavar="HEAD.usda",
                   help="UsdSkel head asset (default: the bundled sample head)")
    p.add_argument("--layer", default=None, metavar="ANIM",
                   help="the animation layer to write (default: SHOT.anim.usdc beside the shot)")
    # not --format: generate's --format names the phoneme file's format
    p.add_argument("--layer-format", choices=["usdc", "usda"], default="usdc",
                   help="the animation layer's format when --layer is not given: usdc "
                        "(crate, the default) or usda (text, every layer readable)")
    p.add_argument("--mapping", default=None, metavar="FILE",
                   help="AU -> blendshape mapping: a JSON file or a bundled name (arkit)")
    p.add_argument("--skel-root", default=None, metavar="PATH",
                   help="the head's SkelRoot prim when it has several (default: the first that fits)")
    p.add_argument("--no-camera", action="store_true", help="do not add the /Camera framing the face")
    p.add_argument("-q", "--quiet", action="store_true", help="no status lines on stderr")


def shot_target(args) -> tuple[str | None, bool]:
    """The shot stage a writer writes (-o, or --add-to's) and whether it adds to it."""
    add_to = getattr(args, "add_to", None)
    return (add_to, True) if add_to else (args.output, False)


def read_text_arg(text: str | None, text_file: str | None, what: str = "text") -> tuple[str, str]:
    """The text from the argument or the file, and where it came from."""
    from pathlib import Path

    from ..errors import InputError, UsageError

    if text is not None and text_file is not None:
        raise UsageError(f"give the {what} as an argument or with a file, not both")
    if text_file is None:
        if text is None:
            raise UsageError(f"no {what}: give it as an argument or with a file option")
        return text, f"{what} argument"
    from ..input_files import refuse_special

    refuse_special(text_file)
    try:
        return Path(text_file).read_text(encoding="utf-8"), text_file
    except FileNotFoundError:
        raise InputError("file not found", text_file) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read as UTF-8 text ({exc.__class__.__name__})", text_file) from None


def add_reader_options(p: argparse.ArgumentParser) -> None:
    """How to read a phoneme file: shared by tracks, compare and generate (--unknown is with
    the generator options)."""
    from ..alphabets import ALPHABETS
    from ..readers import FORMATS

    g = p.add_argument_group("input")
    g.add_argument("--format", choices=list(FORMATS), default=None,
                   help="input format (default: from the extension and content)")
    g.add_argument("--alphabet", choices=["auto", *ALPHABETS], default="auto",
                   help="phone alphabet of INPUT (default: auto, detected and reported)")
    g.add_argument("--tier", default=None, metavar="NAME",
                   help="TextGrid tier holding the phones (default: phones/phone/segments/...)")


def input_source(args: argparse.Namespace):
    """The command's INPUT phoneme file as a pipeline Source, read as the reader options say."""
    from ..pipeline import Source

    return Source("phonemes", args.input, format=args.format, alphabet=args.alphabet,
                  tier=args.tier, unknown=args.unknown)


def settings_for_input(args: argparse.Namespace):
    """The shot settings of a command that reads INPUT (tracks, generate)."""
    from .shot_options import settings_from_args

    return settings_from_args(args, input_source(args))


def read_input(args: argparse.Namespace):
    """The command's INPUT as an Utterance, read as the reader options say."""
    from ..pipeline import read_source

    return read_source(settings_for_input(args)).utterance


def write_stdout(text: str) -> None:
    """Write a command's result to standard output; a reader that stops early (``| head``)
    has what it wanted, so a closed pipe ends the output quietly, as other tools do."""
    try:
        sys.stdout.write(text)
        sys.stdout.flush()
    except BrokenPipeError:
        stdout_closed()


def stdout_closed() -> None:
    """Send what is left of stdout nowhere, so its last flush at exit cannot fail again."""
    with contextlib.suppress(OSError, ValueError):
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
