"""Lip sync as JSON lines: phoneme messages on stdin, frame messages on stdout as they become final.

Reads one client message a line (data/stream-protocol.schema.json, diviseme.StreamProtocol.1:
phonemes, text, listen and pcm (live audio as base64), end, reset), or with --microphone
listens to an input device, and writes the server's messages a line each (ready, frame,
audio, error, end), flushing as every frame becomes final (for a text line, as eSpeak NG's
synthesis makes each audio chunk), so it can sit in a pipe behind a speech engine. The frames are those `diviseme generate` writes for the same utterance,
bit for bit. A message that cannot be used gets an error line naming its field and the
stream goes on; at the end of the input an open utterance is ended. See docs/real-time.md.
"""

from __future__ import annotations

import json
import sys

from ..stream.protocol import MAX_MESSAGE
from . import common
from .shot_options import add_motion_options, settings_from_args

EPILOG = """\
examples:
  echo '{"type":"phonemes","phones":[{"phone":"h","start":0,"end":0.08},{"phone":"@U","start":0.08,"end":0.3}]}' \\
      | diviseme stream --no-motion
  diviseme stream --method cohen-massaro --fps 30 < messages.jsonl > frames.jsonl
  echo '{"type":"text","text":"Hello, world."}' | diviseme stream --frames-only
  diviseme stream --microphone --no-motion      # frames of what the default input hears
  diviseme stream --list-devices
"""


def build_parser():
    p = common.parser("stream", __doc__, EPILOG)
    common.add_generator_options(p)
    add_motion_options(p)
    p.add_argument("--frames-only", action="store_true",
                   help="leave out the audio messages of text lines (frames only)")
    p.add_argument("--schema", action="store_true",
                   help="print the protocol's JSON Schema and exit")
    p.add_argument("--microphone", action="store_true",
                   help="recognise the phones of what an input device hears (16 kHz, "
                        "sounddevice) instead of reading stdin, with provisional frames "
                        "ahead of the final ones; Ctrl-C ends the utterance")
    p.add_argument("--device", metavar="NAME|INDEX",
                   help="the input device for --microphone (default: the system's default "
                        "input); --list-devices lists them")
    p.add_argument("--list-devices", action="store_true",
                   help="list the input devices and exit")
    return p


def _body(args) -> int:
    from ..pipeline import Source
    from ..stream.protocol import Session, schema

    if args.schema:
        common.write_stdout(json.dumps(schema(), indent=2) + "\n")
        return 0
    if args.list_devices:
        from ..stream.microphone import input_devices

        devices = input_devices()
        common.write_stdout("".join(f"{i}\t{name}\n" for i, name in devices))
        if not devices:
            common.info(args, "no input device: PortAudio finds none on this machine")
        return 0
    device = None
    if args.microphone:
        from ..stream.microphone import pick_device

        device = pick_device(args.device)  # refused, naming the devices, before any output
    elif args.device is not None:
        from ..errors import UsageError

        raise UsageError("--device is for --microphone")
    settings = settings_from_args(args, Source("text", None, "", unknown=args.unknown))
    session = Session(settings)
    out = sys.stdout

    def send(messages, each: bool = False) -> None:
        for m in messages:
            if args.frames_only and m["type"] == "audio":
                continue
            out.write(json.dumps(m, separators=(",", ":")) + "\n")
            if each:
                out.flush()
        out.flush()

    send([session.ready()])
    if device is not None:
        _listen(session, device, send)
        return 0
    for line in _lines(sys.stdin.buffer):
        if line is None:
            send([{"type": "error", "field": None, "message": f"a line of more than "
                   f"{MAX_MESSAGE} bytes is not a message: it is skipped"}])
        elif not line.strip():
            continue
        elif b'"text"' in line:  # a line to speak: each message as eSpeak NG's synthesis makes it
            send(session.answers(line), each=True)
        else:
            send(session.handle(line))
    if session.open:
        send(session.handle({"type": "end"}))
    return 0


def _listen(session, device: int, send) -> None:
    """The microphone's sound as one utterance, its frames written as they become final
    (and provisional frames ahead of them), until Ctrl-C (or SIGTERM) ends it: then its
    last frames and end."""
    from .. import interrupts
    from ..stream.microphone import blocks

    # provisional frames too: a microphone's listener wants the mouth to follow now
    send(session.handle({"type": "listen", "rate": 16000, "provisional": True}))
    heard = blocks(device)
    try:
        for pcm in heard:
            send(session.pcm(pcm))
    except interrupts.Interrupted:
        pass
    finally:
        heard.close()
    if session.open:
        send(session.handle({"type": "end"}))


def _lines(stream):
    """stdin's lines as bytes (the JSON decoder names bad UTF-8 as it names bad JSON); None
    for a line longer than MAX_MESSAGE, whose bytes are read past without being held."""
    while True:
        line = stream.readline(MAX_MESSAGE + 1)
        if not line:
            return
        if len(line) > MAX_MESSAGE and not line.endswith(b"\n"):
            while line and not line.endswith(b"\n"):
                line = stream.readline(1 << 16)
            yield None
        else:
            yield line


def main(argv: list[str] | None = None) -> int:
    import signal

    if hasattr(signal, "SIGPIPE"):
        signal.signal(signal.SIGPIPE, signal.SIG_DFL)  # piping into head ends quietly
    args = build_parser().parse_args(argv)
    return common.run("stream", _body, args)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
