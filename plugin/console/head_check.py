"""Check a head asset before it is animated: binding, AU coverage, shapes, landmarks, scale.

Runs the head validators (SkelRoot and binding, every mouth AU reaching the face mesh,
shapes whose offsets are all zero, landmarks on the mouth, up axis, units and a human
size, the living head's shapes and joints) with the given mapping, together with the
other diviseme validators that apply to a head. Without --mapping it says which mapping
it drives the head through and why: the head's own AU names, else the bundled mapping
(arkit, oculus, vowels) whose shapes the head has, by name, alias or fallback. Each finding is printed with its prim
path and advice. Exit status 1 if there is any error, else 0 (warnings alone pass).

examples:
  diviseme head check sample_stages/head/head.usdc
  diviseme head check avatar.usdc --mapping arkit
  diviseme head check vrm-avatar.usdc --mapping vowels
  diviseme head check avatar.usdc --mapping arkit --json
"""

from __future__ import annotations

import json
import sys

from .common import parser, run

NAME = "head check"


def _body(args) -> int:
    from ..database import default_database
    from ..errors import StageError
    from ..usd.binding import mappable_names, used_action_units
    from ..usd.mapping import load_mapping
    from ..usd.mapping_names import choose_mapping
    from ..usd.open_stage import open_stage
    from ..usd.validate.head import check_head, head_context
    from ..usd.validate.rules import HEAD_NAMES, validate_stage

    stage = open_stage(args.head)
    db = default_database()
    mapping, chose = None, None
    if args.mapping:
        mapping = load_mapping(args.mapping, mappable_names(db.au_names))
        chose = f"mapping {mapping.name}: given by --mapping"
    else:
        binding = head_context(stage).binding
        if binding is not None:
            try:
                choice = choose_mapping(binding, mappable_names(db.au_names),
                                        used_action_units(db))
            except StageError:
                choice = None  # the findings below say what does not bind
            if choice is not None:
                mapping = choice.mapping
                what = f"mapping {choice.name}" if choice.mapping else "no mapping"
                chose = f"{what}: {choice.reason} (--mapping picks another)"
    findings = validate_stage(stage, diviseme=True, usd=False, skip=HEAD_NAMES)
    findings = sorted(set(findings + check_head(stage, mapping)),
                      key=lambda f: (f.path, f.validator, f.code, f.message))
    errors = sum(1 for f in findings if f.is_error)
    warnings = sum(1 for f in findings if f.severity == "warning")
    if args.json:
        print(json.dumps({"head": args.head, "mapping": args.mapping, "chosen": chose,
                          "ok": errors == 0,
                          "errors": errors, "warnings": warnings,
                          "findings": [f.to_dict() for f in findings]}, indent=2))
    else:
        if chose:
            print(f"diviseme {NAME}: {chose}")
        for f in findings:
            if not (f.severity == "info" and args.quiet):
                print(f.line())
        if not args.quiet:
            how = f" with mapping {mapping.name}" if mapping is not None else ""
            print(f"diviseme {NAME}: {args.head}{how}: {errors} error(s), {warnings} warning(s)",
                  file=sys.stderr)
    return 1 if errors else 0


def main(argv: list[str] | None = None) -> int:
    p = parser(NAME, __doc__)
    p.add_argument("head", metavar="HEAD", help="the head asset (.usda/.usdc/.usd)")
    p.add_argument("--mapping", metavar="M",
                   help="AU -> blendshape mapping: a JSON file or a bundled name (arkit)")
    p.add_argument("--json", action="store_true", help="print one JSON object with the findings")
    p.add_argument("-q", "--quiet", action="store_true", help="no summary line on stderr")
    return run(NAME, _body, p.parse_args(argv))
