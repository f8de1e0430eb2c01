"""Serve streaming lip sync over WebSocket: text or phonemes in, frames (and audio) out.

Each client gets its own utterances. A WebSocket text message is one client message of the
stream protocol (data/stream-protocol.schema.json, diviseme.StreamProtocol.1): phonemes,
text (spoken with eSpeak NG; its audio comes back as base64 PCM in audio messages), end,
reset; every answer is one message (ready, frame, audio, error, end), sent as soon as it is
made. The frames are those `diviseme generate` writes for the same utterance, bit for bit.
A bad message gets an error naming its field and the server keeps serving every client.

Who may connect: clients that send no Origin header (scripts, game engines), and browser
pages served from this machine (http://localhost:PORT, 127.0.0.1, [::1]: the review pages
of `diviseme web --serve`); other sites' pages only with --allow-origin. With --token or
--token-file every client must give the secret. See docs/real-time.md.
"""

from __future__ import annotations

import os
import sys

from . import common
from .shot_options import add_motion_options, settings_from_args

EPILOG = """\
examples:
  diviseme serve                           # ws://127.0.0.1:8765
  diviseme serve --port 0                  # a free port, printed on stderr
  diviseme serve --fps 30 --method cohen-massaro --allow-origin https://review.example.com
  diviseme serve --host 0.0.0.0 --token-file ~/.diviseme-token   # other machines, with a secret
"""


def build_parser():
    p = common.parser("serve", __doc__, EPILOG)
    p.add_argument("--host", default="127.0.0.1",
                   help="address to listen on (default 127.0.0.1: this machine only)")
    p.add_argument("--port", type=int, default=8765,
                   help="port to listen on (default 8765; 0 picks a free one)")
    p.add_argument("--max-ahead", type=float, default=5.0, metavar="SECONDS",
                   help="how far a phone may end ahead of the wall clock since its utterance's "
                        "first phones came (default 5; 0 turns the check off)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="processes serving clients on the one port (default: the number of "
                        "CPUs, at most 4); each connection goes to the one with the fewest "
                        "open, and stays with it")
    p.add_argument("--allow-origin", action="append", default=[], metavar="ORIGIN",
                   help="also let browser pages of this origin connect (http(s)://HOST[:PORT]; "
                        "null for file:// pages; * for every site, with a warning); repeatable")
    p.add_argument("--token", default=None, metavar="TOKEN",
                   help="a shared secret every client must give: the header Authorization: "
                        "Bearer TOKEN, or ?token=TOKEN in the URL (browsers)")
    p.add_argument("--token-file", default=None, metavar="FILE",
                   help="read the token from FILE (its first line), so it is not in the "
                        "process list")
    p.add_argument("--max-clients", type=int, default=None, metavar="N",
                   help="clients served at once, over all workers; a handshake beyond gets "
                        "HTTP 503 (default: 256 a CPU, fewer where the open-file limit or the "
                        "memory available is smaller)")
    p.add_argument("--quiet", action="store_true", help="no status lines on stderr")
    common.add_generator_options(p)
    add_motion_options(p)
    return p


def _token(args) -> str | None:
    from ..errors import InputError, UsageError

    if args.token is not None and args.token_file is not None:
        raise UsageError("--token and --token-file: give one of them")
    token = args.token
    if args.token_file is not None:
        try:
            with open(args.token_file, encoding="utf-8") as handle:
                token = handle.readline().strip()
        except (OSError, UnicodeDecodeError) as exc:
            raise InputError(f"cannot read the token: {getattr(exc, 'strerror', None) or exc}",
                             args.token_file) from None
        if not token:
            raise InputError("the token file's first line is empty: write the token there",
                             args.token_file)
    elif token is not None and not token.strip():
        raise UsageError("--token: give a non-empty secret")
    return token


def warn(message: str) -> None:
    """A warning on stderr, one line (not silenced by --quiet: it concerns who may connect)."""
    print(f"diviseme serve: warning: {message}", file=sys.stderr, flush=True)


def _body(args) -> int:
    from ..errors import UsageError
    from ..pipeline import Source
    from ..stream.admission import Admission, default_max_clients, is_loopback
    from ..stream.server import StreamServer, serve_workers

    if not 0 <= args.port <= 65535:
        raise UsageError(f"--port {args.port}: use 0 to 65535")
    token = _token(args)
    max_clients = args.max_clients if args.max_clients is not None else default_max_clients()
    if max_clients < 1:
        raise UsageError(f"--max-clients {max_clients}: give 1 or more")
    admission = Admission(tuple(args.allow_origin), token, max_clients)
    if args.max_ahead < 0:
        raise UsageError(f"--max-ahead {args.max_ahead:g}: must not be negative")
    settings = settings_from_args(args, Source("text", None, "", unknown=args.unknown))
    workers = args.workers if args.workers is not None else min(os.cpu_count() or 1, 4)
    if workers < 1:
        raise UsageError(f"--workers {workers}: give 1 or more")

    if admission.any_origin:
        warn("--allow-origin *: any web page the user opens can connect to this server and "
             "make it speak")
    if not is_loopback(args.host):
        warn(f"listening on {args.host}: any machine that can reach it can connect and make "
             "it speak" + ("" if token else "; give --token-file for a shared secret") +
             " (the connection is not encrypted: put a TLS proxy in front beyond a trusted "
             "network)")

    def make(port: int) -> StreamServer:
        return StreamServer(settings, args.host, port, max_ahead_s=args.max_ahead or None,
                            log=common.logger(args), admission=admission)

    def ready(port: int) -> None:
        from .. import interrupts

        interrupts.note(f"while serving ws://{args.host}:{port}")
        common.info(args, f"serving diviseme.StreamProtocol.1 on ws://{args.host}:{port} "
                          f"({settings.method}, {args.fps} fps, {workers} worker"
                          f"{'s' if workers > 1 else ''}, at most {max_clients} clients"
                          f"{', token required' if token else ''}); Ctrl-C stops")

    try:
        if workers == 1:
            _serve_here(make(args.port), ready)
        else:
            serve_workers(make, args.host, args.port, workers, ready)
    except OSError as exc:
        raise UsageError(f"cannot listen on {args.host}:{args.port}: {exc.strerror or exc}") from None
    return 0


def _serve_here(server, ready) -> None:
    """Serve in this process until a signal. The signal only asks the loop to stop: raised
    where the main thread is, it could land inside one of the loop's tasks (a connection
    closing), which would keep it as that task's result and serve on."""
    from .. import interrupts
    from ..stream.server import serve_forever

    def listening(port: int) -> None:
        ready(port)
        if interrupts.requested() is not None:  # it came before the loop could be stopped
            server.stop()

    with interrupts.deferred(), interrupts.on_request(server.stop):
        serve_forever(server, listening)
    interrupts.check()


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return common.run("serve", _body, args)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
