"""Matching a mapping's shape names to a head's, and choosing a bundled mapping for a head.

A mapping names shapes as its file does (``jawOpen``, ``viseme_aa``, ``A``); a head may spell
them otherwise. Each shape is looked for on the head by its name, then by the mapping's
aliases for it, case-insensitively, on the whole name or the part after the last ``.`` or
``:`` (an exporter's prefix). A shape still missing that has fallbacks (jawOpen built from
an open-vowel shape) is driven through the first fallback the head has. The names
themselves live in the mapping files (data/mappings/*.json), never here.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import StageError
from .mapping import Mapping, bundled_mappings, load_mapping

__all__ = ["Resolved", "resolve_names", "Choice", "choose_mapping"]


def _key(name: str) -> str:
    return name.casefold()


def _short(name: str) -> str:
    return _key(name.replace(":", ".").rsplit(".", 1)[-1])


@dataclass(frozen=True)
class Resolved:
    """A mapping in the head's own names, with how each renamed shape was matched."""

    mapping: Mapping
    renamed: dict[str, str]  # mapping shape -> head shape, where they differ
    fallen_back: dict[str, str]  # mapping shape the head lacks -> the head shape standing in
    missing: list[str]  # mapping shapes (not optional) the head has under no name

    def notes(self) -> list[str]:
        out = [f"{old} is driven through {new} (the head has no {old})"
               for old, new in self.fallen_back.items()]
        if self.renamed:
            pairs = [f"{a} -> {b}" for a, b in self.renamed.items() if a not in self.fallen_back]
            if pairs:
                out.append("matched by name: " + ", ".join(pairs[:6])
                           + (f" and {len(pairs) - 6} more" if len(pairs) > 6 else ""))
        return out


def _head_names(binding) -> list[str]:
    names: dict[str, None] = {}
    for mesh in binding.mesh_shapes:
        for name in (*mesh.shapes, *mesh.tokens):
            names.setdefault(name, None)
    for name in binding.shapes:
        names.setdefault(name, None)
    return list(names)


def _find(wanted: list[str], head: list[str]) -> str | None:
    for key in (_key, _short):
        table: dict[str, str] = {}
        for name in head:
            table.setdefault(key(name), name)
        for want in wanted:
            hit = table.get(_key(want))
            if hit is not None:
                return hit
    return None


def resolve_names(mapping: Mapping, binding) -> Resolved:
    """``mapping`` with every shape the head has under another name renamed to the head's."""
    head = _head_names(binding)
    renamed, fallen, missing = {}, {}, []
    for shape in mapping.shapes():
        if binding.tokens_of(shape):
            continue
        hit = _find([shape, *mapping.aliases.get(shape, ())], head)
        if hit is None:
            hit = _find(list(mapping.fallbacks.get(shape, ())), head)
            if hit is not None:
                fallen[shape] = hit
        if hit is not None:
            renamed[shape] = hit
        elif shape not in mapping.optional:
            missing.append(shape)
    return Resolved(mapping.renamed(renamed) if renamed else mapping, renamed, fallen, missing)


@dataclass(frozen=True)
class Choice:
    """The mapping a head is driven through (None: its shapes are named after the AUs)."""

    mapping: Mapping | None
    name: str
    reason: str


def choose_mapping(binding, au_names: list[str], required: list[str]) -> Choice:
    """The head's own AU names when they bind, else the bundled mapping that fits best: every
    shape it needs found (by name, alias or fallback), fewest fallbacks, most shapes."""
    try:
        shape_map = binding.shape_map(au_names, required, None)
        return Choice(None, shape_map.source, "its shapes are named after the action units"
                      if shape_map.source == "names" else "its shapes carry DivisemeActionUnitAPI")
    except StageError:
        pass
    fits, misses = [], []
    for name in bundled_mappings():
        mapping = load_mapping(name, au_names)
        found = resolve_names(mapping, binding)
        if found.missing:
            misses.append((len(found.missing), name, found.missing))
            continue
        try:
            binding.shape_map(au_names, required, mapping)
        except StageError as exc:
            misses.append((len(mapping.shapes()), name, [exc.message]))
            continue
        fits.append((len(found.fallen_back), -len(mapping.shapes()), name, mapping, found))
    if not fits:
        best = min(misses) if misses else None
        detail = (f"; the nearest, {best[1]}, lacks {', '.join(best[2][:6])}"
                  if best else "")
        raise StageError("no bundled mapping fits the head's shapes (bundled: "
                         f"{', '.join(bundled_mappings())}){detail}: give --mapping FILE",
                         binding.where)
    _, _, name, mapping, found = min(fits, key=lambda f: f[:3])
    shapes = [s for s in mapping.shapes() if s not in mapping.optional or s in found.renamed
              or binding.tokens_of(s)]
    listed = ", ".join(shapes[:5]) + (", ..." if len(shapes) > 5 else "")
    reason = (f"the head has all {len(shapes)} of its shapes ({listed})"
              if not found.fallen_back else
              f"the head has {len(shapes) - len(found.fallen_back)} of its {len(shapes)} shapes")
    notes = found.notes()
    if notes:
        reason += "; " + "; ".join(notes)
    others = [f[2] for f in sorted(fits, key=lambda f: f[:3]) if f[2] != name]
    if others:
        reason += f" (also fits: {', '.join(others)})"
    return Choice(mapping, name, reason)
