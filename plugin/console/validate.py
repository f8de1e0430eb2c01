"""Check USD stages with the diviseme validators and USD's own.

Runs every diviseme validator (AU blendshapes, weights, bound shapes, frame coverage,
speech arrays, the database, face landmarks) together with usd-core's own core, geom,
skel, shade, media and utils validators. Each finding is printed on stdout with its prim
path; checking goes on past every finding and past stages that fail to open. The exit
status is 1 if any stage has an error or cannot be opened, else 0 (warnings alone pass).

    diviseme validate shot.usda
    diviseme validate --json sample_stages/*.usda
"""

from __future__ import annotations

import json
import sys

from ..errors import DivisemeError
from .common import parser, run

NAME = "validate"


def _check(path: str, args) -> dict:
    from ..usd.validate.rules import validate_file

    try:
        findings = validate_file(path, diviseme=not args.usd_only, usd=not args.diviseme_only)
    except DivisemeError as exc:
        return {"stage": path, "opened": False, "message": str(exc), "findings": []}
    return {"stage": path, "opened": True, "message": None, "findings": findings}


def _body(args) -> int:
    results = [_check(path, args) for path in args.stages]
    errors = sum(1 for r in results for f in r["findings"] if f.is_error)
    warnings = sum(1 for r in results for f in r["findings"] if f.severity == "warning")
    unopened = [r for r in results if not r["opened"]]
    for r in unopened:
        print(f"diviseme {NAME}: error: {r['message']}", file=sys.stderr)
    if args.json:
        print(json.dumps({
            "ok": errors == 0 and not unopened,
            "errors": errors,
            "warnings": warnings,
            "stages": [{"stage": r["stage"], "opened": r["opened"], "message": r["message"]}
                       for r in results],
            "findings": [{"stage": r["stage"], **f.to_dict()} for r in results
                         for f in r["findings"]],
        }, indent=2))
    else:
        for r in results:
            for f in r["findings"]:
                if f.severity == "info" and args.quiet:
                    continue
                prefix = f"{r['stage']}: " if len(results) > 1 else ""
                print(prefix + f.line())
        if not args.quiet:
            checked = len(results) - len(unopened)
            print(f"diviseme {NAME}: {errors} error(s), {warnings} warning(s) in {checked} "
                  f"stage(s)" + (f"; {len(unopened)} could not be opened" if unopened else ""),
                  file=sys.stderr)
    return 1 if errors or unopened else 0


def main(argv: list[str] | None = None) -> int:
    p = parser(NAME, __doc__)
    p.add_argument("stages", nargs="+", metavar="STAGE", help="USD file(s) to check")
    p.add_argument("--json", action="store_true",
                   help="print one JSON object: ok, counts, stages and the list of findings")
    which = p.add_mutually_exclusive_group()
    which.add_argument("--diviseme-only", action="store_true",
                       help="run only the diviseme validators")
    which.add_argument("--usd-only", action="store_true", help="run only USD's own validators")
    p.add_argument("-q", "--quiet", action="store_true", help="no summary line on stderr")
    return run(NAME, _body, p.parse_args(argv))
