"""Checks that a stage composes: every sublayer, reference and payload it names can be opened."""

from __future__ import annotations

import re

from .findings import Finding, error

_ASSET = re.compile(r"@([^@]+)@")


def composition_problems(stage) -> list[tuple[str, str]]:
    """(kind, message) for each composition error of ``stage``, USD's wording kept."""
    out = []
    for problem in stage.GetCompositionErrors():
        kind = type(problem).__name__.removeprefix("Error")
        out.append((kind, str(problem).strip()))
    return out


def missing_asset(message: str) -> str | None:
    """The first asset path USD named in a composition error, e.g. the missing sublayer."""
    match = _ASSET.search(message)
    return match.group(1) if match else None


def check_layers_compose(stage) -> list[Finding]:
    """Stage validator: each composition error (a missing sublayer, reference or payload) is an error."""
    out = []
    for kind, message in composition_problems(stage):
        asset = missing_asset(message)
        text = f"{kind}: {message}" if asset is None else f"cannot open {asset} ({kind}): {message}"
        out.append(error("DoesNotCompose", "/", text))
    return out


__all__ = ["check_layers_compose", "composition_problems", "missing_asset"]
