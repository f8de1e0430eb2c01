"""List the readers, exporters and alphabets found, where each came from, and plugins that failed.

diviseme finds its formats in plugin manifests (diviseme.PluginManifest.1): first those
named by $DIVISEME_PLUGIN_MANIFEST_PATH (separated by the path separator), then those of
packages registered under the 'diviseme.plugins' entry-point group, then its own
(diviseme/data/plugins.json). When two register one name the first wins; a manifest or
module that cannot be loaded is reported here and skipped everywhere. --markdown prints
the tables docs/input-formats.md holds. Exit 1 when any plugin failed to load.

examples:
  diviseme plugins
  DIVISEME_PLUGIN_MANIFEST_PATH=studio/plugin_manifest.json diviseme plugins
  diviseme plugins --markdown
"""

from __future__ import annotations

import argparse
import sys

from .common import parser, run

TITLES = {"readers": ("--format", "Extension", "What it is"),
          "exporters": ("--to", "Extension", "What it writes")}


def build_parser() -> argparse.ArgumentParser:
    p = parser("plugins", __doc__)
    p.add_argument("--markdown", action="store_true",
                   help="the readers and exporters as the Markdown tables of the docs")
    return p


def markdown_table(kind: str) -> str:
    """The docs table of the registered readers or exporters."""
    from ..registry import registry

    head = TITLES[kind]
    rows = [f"| {' | '.join(head)} |", "| --- | --- | --- |"]
    for e in registry().all(kind):
        suffixes = ", ".join(f"`{s}`" for s in e.suffixes)
        rows.append(f"| `{e.name}` | {suffixes} | {e.description} |")
    return "\n".join(rows) + "\n"


def body(args: argparse.Namespace) -> int:
    from ..registry import registry

    reg = registry()
    if args.markdown:
        print("\n".join(markdown_table(kind) for kind in TITLES), end="")
        return 0
    for kind in ("readers", "exporters", "alphabets"):
        print(f"{kind}:")
        for e in reg.all(kind):
            what = " ".join(e.suffixes) if e.kind != "alphabets" else str(e.table)
            print(f"  {e.name:<10} {what:<18} {e.origin}")
    for problem in reg.problems:
        print(f"diviseme plugins: {problem}", file=sys.stderr)
    return 1 if reg.problems else 0


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return run("plugins", body, args)
