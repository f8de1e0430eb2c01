"""Print the shell lines that let usdview and other USD hosts load diviseme's shots.

USD hosts that do not import diviseme (usdview, usdrecord, a DCC's USD plug-in) find the
codeless diviseme schema through the PXR_PLUGINPATH_NAME environment variable, and the
bundled head (@diviseme_sample_head.usda@ in a shot) through PXR_AR_DEFAULT_SEARCH_PATH.
This prints the lines to export them, keeping whatever the variables already hold:

    eval "$(diviseme env)"
    usdview shot.usda

With --json it prints an object instead: the folders, the variables' new values, and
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


def export_line(folder: str, variable: str = VARIABLE) -> str:
    """``export VARIABLE=<folder>`` keeping an existing value after it (POSIX shells)."""
    return (f"export {variable}={shlex.quote(folder)}"
            f"${{{variable}:+{os.pathsep}${variable}}}")


def _body(args) -> int:
    from .. import __version__
    from ..usd.placement import SEARCH_VARIABLE, sample_head_folder
    from ..usd.registration import is_available, schema_dir

    folder = str(schema_dir())
    heads = sample_head_folder()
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
            "search_variable": SEARCH_VARIABLE,
            "head_dir": str(heads) if heads else None,
            "search_export": export_line(str(heads), SEARCH_VARIABLE) if heads else None,
        }, indent=2))
    else:
        print(export_line(folder))
        if heads is not None:
            print(export_line(str(heads), SEARCH_VARIABLE))
    return 0


def main(argv: list[str] | None = None) -> int:
    p = parser(NAME, __doc__)
    p.add_argument("--json", action="store_true", help="print an object instead of a shell line")
    return run(NAME, _body, p.parse_args(argv))
