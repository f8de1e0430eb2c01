"""Print the shell line that lets usdview and other USD hosts load the diviseme schema.

USD hosts that do not import diviseme (usdview, usdrecord, a DCC's USD plug-in) find the
codeless diviseme schema through the PXR_PLUGINPATH_NAME environment variable. This
prints the line to export it, keeping whatever the variable already holds:

    eval "$(diviseme env)"
    usdview shot.usda

With --json it prints an object instead: the folder, the variable's new value, and
whether this process has the schema registered.
"""

from __future__ import annotations

import json
import os
import shlex

from .common import parser, run

NAME = "env"
VARIABLE = "PXR_PLUGINPATH_NAME"


def plugin_path_value(folder: str, current: str | None) -> str:
    """The variable's value with ``folder`` first and no duplicate entries."""
    parts = [folder] + [p for p in (current or "").split(os.pathsep) if p and p != folder]
    return os.pathsep.join(parts)


def export_line(folder: str) -> str:
    """``export PXR_PLUGINPATH_NAME=<folder>`` keeping an existing value (POSIX shells)."""
    return (f"export {VARIABLE}={shlex.quote(folder)}"
            f"${{{VARIABLE}:+{os.pathsep}${VARIABLE}}}")


def _body(args) -> int:
    from .. import __version__
    from ..usd.registration import is_available, schema_dir

    folder = str(schema_dir())
    if args.json:
        try:
            from pxr import Usd

            usd_version = ".".join(str(n) for n in Usd.GetVersion())
        except ImportError:
            usd_version = None
        print(json.dumps({
            "variable": VARIABLE,
            "schema_dir": folder,
            "value": plugin_path_value(folder, os.environ.get(VARIABLE)),
            "export": export_line(folder),
            "registered": is_available(),
            "usd_version": usd_version,
            "diviseme_version": __version__,
        }, indent=2))
    else:
        print(export_line(folder))
    return 0


def main(argv: list[str] | None = None) -> int:
    p = parser(NAME, __doc__)
    p.add_argument("--json", action="store_true", help="print an object instead of a shell line")
    return run(NAME, _body, p.parse_args(argv))
