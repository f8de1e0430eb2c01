"""The di-viseme database as a DivisemeDatabase prim: read it, check it, author it.

    python -m diviseme.usd.database -o sample_stages/database.usda   # the bundled one as USD
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..database import SCHEMA, Database, default_database
from ..errors import DatabaseError, DivisemeError
from . import schema as s

DEFAULT_PRIM_PATH = "/Database"
KNOWN_VERSIONS = (1,)
#: Parallel array families: the first array names the entries, the others must match it.
FAMILIES = {
    "action units": (s.DB_ACTION_UNITS, s.DB_AU_INDICES, s.DB_AU_DESCRIPTIONS, s.DB_AU_GROUPS),
    "vowel centres": (s.DB_VOWEL_GROUPS, s.DB_VOWEL_AUS, s.DB_VOWEL_DEGREES, s.DB_VOWEL_REASONS),
    "transitions": (s.DB_TRANSITION_KINDS, s.DB_TRANSITION_FROM, s.DB_TRANSITION_TO,
                    s.DB_TRANSITION_AUS, s.DB_TRANSITION_DEGREES, s.DB_TRANSITION_REASONS),
    "viseme groups": (s.DB_VISEME_GROUPS, s.DB_VISEME_MEMBERS),
}
#: Arrays that may be left unauthored (empty) without making the database incomplete.
OPTIONAL = {s.DB_AU_DESCRIPTIONS, s.DB_AU_GROUPS, s.DB_VOWEL_REASONS, s.DB_TRANSITION_REASONS}


def _float32(value) -> float:
    """A float attribute's value as the shortest decimal that is that float32 (0.85, not
    0.8500000238), so a database read back from USD equals its data file."""
    import numpy as np

    return float(np.format_float_positional(np.float32(value), unique=True, trim="-"))


def _where(prim) -> str:
    layer = prim.GetStage().GetRootLayer()
    name = layer.realPath or layer.identifier
    return f"{name}:{prim.GetPath()}"


# --- finding the prim ------------------------------------------------------------------

def find_database_prim(source, prim_path: str | None = None):
    """(stage, prim): the DivisemeDatabase prim of a file path, Usd.Stage or Usd.Prim.

    The stage comes back too because a prim expires with the last reference to its stage.
    """
    from pxr import Usd

    if isinstance(source, Usd.Prim):
        prim = source
        stage = prim.GetStage()
    else:
        if isinstance(source, Usd.Stage):
            stage = source
        else:
            from .open_stage import open_stage

            stage = open_stage(source)
        where = stage.GetRootLayer().realPath or stage.GetRootLayer().identifier
        if prim_path:
            prim = stage.GetPrimAtPath(prim_path)
            if not prim:
                raise DatabaseError(f"no prim at {prim_path}", where)
        else:
            default = stage.GetDefaultPrim()
            if default and default.GetTypeName() == s.DATABASE_TYPE:
                prim = default
            else:
                found = [p for p in stage.Traverse() if p.GetTypeName() == s.DATABASE_TYPE]
                if not found:
                    raise DatabaseError(f"no {s.DATABASE_TYPE} prim on the stage", where)
                if len(found) > 1:
                    paths = ", ".join(str(p.GetPath()) for p in found)
                    raise DatabaseError(f"several {s.DATABASE_TYPE} prims ({paths}); name one "
                                        "as its defaultPrim or pass prim_path", where)
                prim = found[0]
    if prim.GetTypeName() != s.DATABASE_TYPE:
        raise DatabaseError(f"the prim is a {prim.GetTypeName() or 'typeless prim'}, "
                            f"not a {s.DATABASE_TYPE}", _where(prim))
    return stage, prim


# --- reading ---------------------------------------------------------------------------

def _arrays(prim) -> dict[str, list]:
    out = {}
    for family in FAMILIES.values():
        for name in family:
            attr = prim.GetAttribute(name)
            value = attr.Get() if attr else None
            out[name] = list(value) if value is not None else []
    return out


def _shape_problems(prim, arrays: dict[str, list]) -> list[str]:
    problems = []
    version = prim.GetAttribute(s.DB_SCHEMA_VERSION).Get() if prim.HasAttribute(
        s.DB_SCHEMA_VERSION) else None
    version = str(version or f"{SCHEMA}.1")
    stem, _, number = version.rpartition(".")
    if stem != SCHEMA or not number.isdigit() or int(number) not in KNOWN_VERSIONS:
        known = ", ".join(f"{SCHEMA}.{n}" for n in KNOWN_VERSIONS)
        problems.append(f"{s.DB_SCHEMA_VERSION} is {version!r}; this reader knows {known}")
    for label, (lead, *rest) in FAMILIES.items():
        count = len(arrays[lead])
        for name in rest:
            n = len(arrays[name])
            if n != count and not (n == 0 and name in OPTIONAL):
                problems.append(f"{label}: {name} has {n} entries but {lead} has {count}; "
                                "parallel arrays must be the same length")
    return problems


def _as_dict(prim, arrays: dict[str, list]) -> dict:
    def text(name, default=""):
        attr = prim.GetAttribute(name)
        value = attr.Get() if attr else None
        return str(value) if value is not None else default

    def opt(name, i, default=""):
        values = arrays[name]
        return values[i] if i < len(values) else default

    aus = [{"index": int(arrays[s.DB_AU_INDICES][i]), "name": str(name),
            "description": str(opt(s.DB_AU_DESCRIPTIONS, i)),
            "group": str(opt(s.DB_AU_GROUPS, i, "mouth"))}
           for i, name in enumerate(arrays[s.DB_ACTION_UNITS])]
    centres = [{"group": str(group), "action_unit": str(arrays[s.DB_VOWEL_AUS][i]),
                "degree": _float32(arrays[s.DB_VOWEL_DEGREES][i]),
                "reason": str(opt(s.DB_VOWEL_REASONS, i))}
               for i, group in enumerate(arrays[s.DB_VOWEL_GROUPS])]
    transitions = [{"kind": str(kind), "from": str(arrays[s.DB_TRANSITION_FROM][i]),
                    "to": str(arrays[s.DB_TRANSITION_TO][i]),
                    "action_unit": str(arrays[s.DB_TRANSITION_AUS][i]),
                    "degree": _float32(arrays[s.DB_TRANSITION_DEGREES][i]),
                    "reason": str(opt(s.DB_TRANSITION_REASONS, i))}
                   for i, kind in enumerate(arrays[s.DB_TRANSITION_KINDS])]
    return {"schema": text(s.DB_SCHEMA_VERSION, f"{SCHEMA}.1"), "name": text(s.DB_NAME),
            "description": text(s.DB_DESCRIPTION), "action_units": aus,
            "vowel_centres": centres, "transitions": transitions}


def database_problems(prim) -> list[str]:
    """Every reason the prim is not a complete, usable database (empty when it is)."""
    arrays = _arrays(prim)
    problems = _shape_problems(prim, arrays)
    if problems:
        return problems
    try:
        Database(_as_dict(prim, arrays), where=_where(prim))
    except DatabaseError as exc:
        problems.extend(line.strip() for line in exc.message.splitlines()[1:] if line.strip())
    return problems


def read_database(source, prim_path: str | None = None) -> Database:
    """Read a DivisemeDatabase prim (from a path, stage or prim) as a checked Database.

    With no ``prim_path`` the stage's defaultPrim is used if it is a DivisemeDatabase,
    else the only one on the stage. Values are the composed ones, so an override of
    transitionDegrees in a stronger layer is what the generator gets.
    """
    _stage, prim = find_database_prim(source, prim_path)
    arrays = _arrays(prim)
    problems = _shape_problems(prim, arrays)
    if problems:
        raise DatabaseError(f"{len(problems)} problem(s) in the di-viseme database:\n  "
                            + "\n  ".join(problems), _where(prim))
    return Database(_as_dict(prim, arrays), where=_where(prim))


def read_viseme_groups(source, prim_path: str | None = None) -> dict[str, tuple[str, ...]]:
    """Viseme group -> SAMPA members as the database prim records them."""
    _stage, prim = find_database_prim(source, prim_path)
    arrays = _arrays(prim)
    return {str(g): tuple(str(m).split()) for g, m in
            zip(arrays[s.DB_VISEME_GROUPS], arrays[s.DB_VISEME_MEMBERS])}


# --- writing ---------------------------------------------------------------------------

def database_values(db: Database, viseme_table=None, description: str = "") -> list[tuple]:
    """(property name, Sdf value type name, value) for every DivisemeDatabase property."""
    from ..visemes import default_viseme_table

    table = viseme_table or default_viseme_table()
    aus, centres = db.action_units, list(db.vowel_centres.items())
    trans = []
    for (kind, consonant, vowel), entry in db.transitions.items():
        src, dst = (consonant, vowel) if kind == "CV" else (vowel, consonant)
        trans.append((kind, src, dst, entry))
    groups = list(table.groups.values())
    return [
        (s.DB_NAME, "String", db.name),
        (s.DB_SCHEMA_VERSION, "String", db.schema),
        (s.DB_DESCRIPTION, "String", description),
        (s.DB_ACTION_UNITS, "TokenArray", [a.name for a in aus]),
        (s.DB_AU_INDICES, "IntArray", [a.index for a in aus]),
        (s.DB_AU_DESCRIPTIONS, "StringArray", [a.description for a in aus]),
        (s.DB_AU_GROUPS, "TokenArray", [a.group for a in aus]),
        (s.DB_VOWEL_GROUPS, "TokenArray", [g for g, _ in centres]),
        (s.DB_VOWEL_AUS, "TokenArray", [e.action_unit for _, e in centres]),
        (s.DB_VOWEL_DEGREES, "FloatArray", [e.degree for _, e in centres]),
        (s.DB_VOWEL_REASONS, "StringArray", [e.reason for _, e in centres]),
        (s.DB_TRANSITION_KINDS, "TokenArray", [t[0] for t in trans]),
        (s.DB_TRANSITION_FROM, "TokenArray", [t[1] for t in trans]),
        (s.DB_TRANSITION_TO, "TokenArray", [t[2] for t in trans]),
        (s.DB_TRANSITION_AUS, "TokenArray", [t[3].action_unit for t in trans]),
        (s.DB_TRANSITION_DEGREES, "FloatArray", [t[3].degree for t in trans]),
        (s.DB_TRANSITION_REASONS, "StringArray", [t[3].reason for t in trans]),
        (s.DB_VISEME_GROUPS, "TokenArray", [g.id for g in groups]),
        (s.DB_VISEME_MEMBERS, "StringArray", [" ".join(g.members) for g in groups]),
    ]


def author_database(stage, path: str, db: Database, viseme_table=None, description: str = ""):
    """Define a DivisemeDatabase prim at ``path`` on the stage's edit target; return it."""
    from pxr import Sdf

    s.ensure_registered()
    prim = stage.DefinePrim(path, s.DATABASE_TYPE)
    for name, type_name, value in database_values(db, viseme_table, description):
        attr = prim.GetAttribute(name) or prim.CreateAttribute(
            name, getattr(Sdf.ValueTypeNames, type_name), False, Sdf.VariabilityUniform)
        attr.Set(value)
    return prim


def write_database(db: Database, path: str | Path, prim_path: str = DEFAULT_PRIM_PATH,
                   description: str = "") -> Path:
    """Write ``db`` as a one-prim USD layer (.usda or .usdc by extension), atomically."""
    from pxr import Usd, UsdGeom

    from ..atomic import atomic_path

    path = Path(path)
    if path.suffix.lower() not in (".usda", ".usdc", ".usd"):
        raise DatabaseError("a database layer is written as .usda, .usdc or .usd", str(path))
    with atomic_path(path) as tmp:
        stage = Usd.Stage.CreateNew(str(tmp))
        stage.GetRootLayer().documentation = (
            "A di-viseme database as a DivisemeDatabase prim, written by diviseme.usd.database.")
        UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
        UsdGeom.SetStageMetersPerUnit(stage, 1.0)
        prim = author_database(stage, prim_path, db, description=description)
        stage.SetDefaultPrim(prim)
        stage.GetRootLayer().Save()
    return path


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m diviseme.usd.database",
                                description="Write a di-viseme database as a USD layer.")
    p.add_argument("-o", "--output", default="sample_stages/database.usda")
    p.add_argument("--from", dest="source", default=None,
                   help="database JSON or USD file (default: the bundled database)")
    args = p.parse_args(argv)
    try:
        from ..database import read_json_database
        from ..datafiles import bundled

        if args.source is None:
            db = default_database()
        elif Path(args.source).suffix.lower() in (".usd", ".usda", ".usdc", ".usdz"):
            db = read_database(args.source)
        else:
            db = read_json_database(args.source)
        text = "" if args.source else str(bundled("database.json", SCHEMA).get("description", ""))
        print(write_database(db, args.output, description=text))
    except DivisemeError as exc:
        print(f"diviseme.usd.database: error: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
