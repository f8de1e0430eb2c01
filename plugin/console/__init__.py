"""The ``diviseme`` command: dispatches to one module per sub-command."""

from __future__ import annotations

import importlib
import sys

from .. import __version__

#: sub-command -> module under diviseme.console; each module has ``main(argv) -> int``
COMMANDS = {
    "tracks": "tracks",
    "compare": "compare",
    "generate": "generate",
    "head": "head",
    "env": "env",
    "plugins": "plugins",
    "validate": "validate",
    "measure": "measure",
    "render": "render",
    "preview": "preview",
    "say": "say",
    "stream": "stream",
    "serve": "serve",
    "sync": "sync",
    "retime": "retime",
    "export": "export",
    "web": "web",
    "batch": "batch",
    "farm": "farm",
    "samples": "samples",
    "demo": "demo",
}


def _summary(module_name: str) -> str:
    """The first line of a command module's docstring, read from its source: importing
    every command (and the USD libraries behind them) only to list them took a third of
    a second and over 100 MiB."""
    import ast
    import importlib.util
    import tokenize

    try:
        spec = importlib.util.find_spec(f"diviseme.console.{module_name}")
    except ImportError:
        spec = None
    if spec is None or not spec.origin or not spec.origin.endswith(".py"):
        return "(not available in this build)"
    try:
        with tokenize.open(spec.origin) as f:
            for token in tokenize.generate_tokens(f.readline):
                if token.type in (tokenize.COMMENT, tokenize.NL, tokenize.NEWLINE):
                    continue
                if token.type != tokenize.STRING:
                    return ""
                doc = ast.literal_eval(token.string)
                return doc.strip().splitlines()[0] if doc.strip() else ""
    except (OSError, SyntaxError, ValueError, tokenize.TokenError):
        return ""
    return ""


def usage() -> str:
    lines = [f"diviseme {__version__}: di-viseme lip sync for USD pipelines", "",
             "usage: diviseme COMMAND [options]   (diviseme COMMAND --help for details)", "",
             "commands:"]
    for name, module in COMMANDS.items():
        lines.append(f"  {name:<10} {_summary(module)}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    from .common import stdout_closed

    try:
        code = _dispatch(list(sys.argv[1:] if argv is None else argv))
        sys.stdout.flush()
    except BrokenPipeError:  # stdout's reader stopped early (| head): it has what it wanted
        stdout_closed()
        return 0
    return code


def _dispatch(argv: list[str]) -> int:
    if not argv or argv[0] in ("-h", "--help", "help"):
        print(usage())
        return 0
    if argv[0] == "--version":
        print(__version__)
        return 0
    name = argv[0]
    if name not in COMMANDS:
        print(f"diviseme: unknown command {name!r}; commands: {', '.join(COMMANDS)}", file=sys.stderr)
        return 2
    try:
        module = importlib.import_module(f"diviseme.console.{COMMANDS[name]}")
    except ModuleNotFoundError as exc:
        if exc.name == f"diviseme.console.{COMMANDS[name]}":
            print(f"diviseme {name}: this command is not available in this build", file=sys.stderr)
            return 2
        raise
    rest = argv[1:]
    from .common import wants_help

    if wants_help(rest):  # the command's own usage, whatever else was typed with it
        sub = getattr(module, "SUBCOMMANDS", {})
        rest = [rest[0], "--help"] if rest and rest[0] in sub else ["--help"]
    return int(module.main(rest) or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
