"""Readers, exporters and alphabets found from plugin manifests: first $DIVISEME_PLUGIN_MANIFEST_PATH,
then the ``diviseme.plugins`` entry points, then the built-ins (plugin/data/plugins.json).

A manifest (``diviseme.PluginManifest.1``) lists ``readers`` and ``exporters`` as
``{name, module, suffixes, description}`` and ``alphabets`` as ``{name, table}`` (a
``diviseme.Alphabet`` file relative to the manifest). An entry point of the group names a
package that holds ``plugin_manifest.json``. When two sources register the same name the
first one wins and the other is reported; a manifest or module that fails to load is
reported and skipped, never fatal.
"""

from __future__ import annotations

import importlib
import json
import os
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path

from .datafiles import data_path
from .errors import InputError

SCHEMA = "diviseme.PluginManifest"
VERSION = 1
ENV = "DIVISEME_PLUGIN_MANIFEST_PATH"
GROUP = "diviseme.plugins"
MANIFEST_NAME = "plugin_manifest.json"
KINDS = ("readers", "exporters", "alphabets")

__all__ = ["Entry", "Registry", "registry", "build_registry", "check_module", "ENV", "GROUP",
           "KINDS"]


@dataclass(frozen=True)
class Entry:
    """One registered reader, exporter or alphabet and the manifest it came from."""

    kind: str
    name: str
    origin: str  # the manifest file, or "entry point NAME (dist)"
    module: str | None = None
    suffixes: tuple[str, ...] = ()
    description: str = ""
    table: Path | None = None  # alphabets: the diviseme.Alphabet file

    @property
    def builtin(self) -> bool:
        """Whether diviseme's own manifest registered it."""
        return self.origin == str(data_path("plugins.json"))

    def load(self):
        """The entry's module, imported; InputError naming the plugin when it cannot be."""
        try:
            return importlib.import_module(self.module)
        except Exception as exc:  # a broken plugin is reported, not a traceback
            raise InputError(f"the {self.kind[:-1]} {self.name!r} cannot be loaded: "
                             f"{exc.__class__.__name__}: {exc}", self.origin) from None


@dataclass
class Registry:
    """Every registered entry by kind and name, in precedence order, and what went wrong."""

    entries: dict[str, dict[str, Entry]] = field(default_factory=lambda: {k: {} for k in KINDS})
    problems: list[str] = field(default_factory=list)

    def names(self, kind: str) -> list[str]:
        """The registered names of ``kind``, in precedence order."""
        return list(self.entries[kind])

    def all(self, kind: str) -> list[Entry]:
        """The registered entries of ``kind``, in precedence order."""
        return list(self.entries[kind].values())

    def get(self, kind: str, name: str) -> Entry:
        """The entry ``name`` of ``kind``, or InputError listing what there is."""
        found = self.entries[kind].get(name)
        if found is None:
            raise InputError(f"no {kind[:-1]} named {name!r}; there are "
                             f"{', '.join(self.entries[kind]) or 'none'}")
        return found

    def by_suffix(self, kind: str, suffix: str) -> list[Entry]:
        """The entries of ``kind`` that claim ``suffix`` (any case), in precedence order."""
        suffix = suffix.lower()
        return [e for e in self.entries[kind].values() if suffix in e.suffixes]

    def suffixes(self, kind: str) -> list[str]:
        """Every suffix the entries of ``kind`` claim, sorted."""
        return sorted({s for e in self.entries[kind].values() for s in e.suffixes})

    def add_manifest(self, doc: dict, origin: str, folder: Path | None) -> None:
        """Register a manifest's entries behind those already here (first one wins)."""
        tag = str(doc.get("schema", ""))
        if tag != f"{SCHEMA}.{VERSION}":
            self.problems.append(f"{origin}: schema is {tag!r}; this version reads "
                                 f"{SCHEMA}.{VERSION}; skipped")
            return
        for kind in KINDS:
            for item in doc.get(kind, []) or []:
                try:
                    entry = _entry(kind, item, origin, folder)
                except (KeyError, TypeError, ValueError) as exc:
                    self.problems.append(f"{origin}: a {kind[:-1]} entry is malformed "
                                         f"({exc.__class__.__name__}: {exc}); skipped")
                    continue
                held = self.entries[kind].get(entry.name)
                if held is not None:
                    self.problems.append(f"{origin}: the {kind[:-1]} {entry.name!r} is already "
                                         f"registered by {held.origin}; the first one is used")
                    continue
                self.entries[kind][entry.name] = entry


def _entry(kind: str, item: dict, origin: str, folder: Path | None) -> Entry:
    if not isinstance(item, dict):
        raise TypeError("an entry is a JSON object")
    name = str(item["name"])
    if not name:
        raise ValueError("no name")
    if kind == "alphabets":
        table = Path(item["table"])
        return Entry(kind, name, origin, table=table if table.is_absolute() or folder is None
                     else folder / table)
    suffixes = tuple(str(s).lower() for s in item.get("suffixes", []))
    if not all(s.startswith(".") for s in suffixes):
        raise ValueError("suffixes start with '.'")
    return Entry(kind, name, origin, module=str(item["module"]), suffixes=suffixes,
                 description=str(item.get("description", "")))


def _read_manifest(path: Path, reg: Registry, origin: str | None = None) -> None:
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        reg.problems.append(f"{path}: cannot read the plugin manifest "
                            f"({exc.__class__.__name__}); skipped")
        return
    if not isinstance(doc, dict):
        reg.problems.append(f"{path}: a plugin manifest is a JSON object; skipped")
        return
    reg.add_manifest(doc, origin or str(path), path.parent)


def _entry_point_manifests(reg: Registry, entry_points=None) -> None:
    from importlib.metadata import entry_points as found

    points = found(group=GROUP) if entry_points is None else entry_points
    for point in sorted(points, key=lambda p: p.name):
        origin = f"entry point {point.name} ({point.value})"
        try:
            package = point.load()
            folder = Path(package.__file__).parent
        except Exception as exc:  # a plugin that fails to load is skipped, never fatal
            reg.problems.append(f"{origin}: cannot be loaded ({exc.__class__.__name__}: "
                                f"{exc}); skipped")
            continue
        path = folder / MANIFEST_NAME
        if not path.is_file():
            reg.problems.append(f"{origin}: no {MANIFEST_NAME} in {folder}; skipped")
            continue
        _read_manifest(path, reg, f"{origin}: {path}")


def build_registry(env: str | None = None, entry_points=None, builtins: bool = True) -> Registry:
    """A registry from the manifests in ``env`` (os.pathsep-separated; default
    $DIVISEME_PLUGIN_MANIFEST_PATH), the entry points, then the built-in manifest."""
    reg = Registry()
    env = os.environ.get(ENV, "") if env is None else env
    for item in (p for p in env.split(os.pathsep) if p.strip()):
        _read_manifest(Path(item), reg)
    _entry_point_manifests(reg, entry_points)
    if builtins:
        _read_manifest(data_path("plugins.json"), reg)
    return reg


@cache
def registry() -> Registry:
    """The process's registry, built once."""
    return build_registry()


def check_module(entry: Entry, *functions: str):
    """The entry's module when it defines ``functions``; InputError saying which it lacks."""
    module = entry.load()
    missing = [f for f in functions if not callable(getattr(module, f, None))]
    if missing:
        raise InputError(f"the {entry.kind[:-1]} {entry.name!r} ({entry.module}) defines no "
                         f"{', '.join(missing)}()", entry.origin)
    return module

