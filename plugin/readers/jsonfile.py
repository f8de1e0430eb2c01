"""Parsing JSON label files with errors that name the file and line."""

from __future__ import annotations

import json

from ..errors import InputError


def loads(text: str, source: str):
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"not valid JSON: {exc.msg}", f"{source}:{exc.lineno}") from None
    except (ValueError, RecursionError) as exc:
        # ValueError: an integer too long to convert; RecursionError: absurd nesting.
        raise InputError(f"not usable JSON ({exc.__class__.__name__})", source) from None


def expect(value, kind: type | tuple[type, ...], what: str, where: str):
    """``value`` when it is of ``kind`` (bool never counts as a number)."""
    wrong = isinstance(value, bool) and bool not in (kind if isinstance(kind, tuple) else (kind,))
    if wrong or not isinstance(value, kind):
        names = {dict: "an object", list: "a list", str: "a string", int: "an integer",
                 float: "a number"}
        wanted = " or ".join(names.get(k, k.__name__) for k in
                             (kind if isinstance(kind, tuple) else (kind,)))
        raise InputError(f"{what} must be {wanted}, not {json.dumps(value)[:60]}", where)
    if isinstance(value, str):
        try:
            value.encode("utf-8")
        except UnicodeEncodeError:
            raise InputError(f"{what} holds a lone surrogate ({json.dumps(value)[:60]}), which is "
                             "not Unicode text; write the character itself", where) from None
    return value
