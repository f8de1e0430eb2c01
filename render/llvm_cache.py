"""The LLVM probe's verdicts, kept per library (path, size, modification time) in the user's cache folder."""

from __future__ import annotations

import contextlib
import glob
import importlib.util
import json
import os
from pathlib import Path

SCHEMA = "diviseme.LlvmProbe.1"
KEEP = 32  # verdicts kept; the oldest go first
#: where Debian, Ubuntu, Fedora and Homebrew put libLLVM
LLVM_GLOBS = ("/usr/lib/*-linux-gnu/libLLVM*.so*", "/usr/lib/llvm-*/lib/libLLVM*.so*",
              "/usr/lib64/libLLVM*.so*", "/opt/homebrew/opt/llvm/lib/libLLVM*.dylib")


def cache_file() -> Path:
    """$XDG_CACHE_HOME/diviseme/llvm-probe.json (~/.cache when it is not set)."""
    from diviseme.disk_cache import cache_folder

    return cache_folder("llvm-probe.json")


def installed() -> list[str]:
    return sorted({p for g in LLVM_GLOBS for p in glob.glob(g)})


def _stamp(path: str) -> str:
    try:
        st = os.stat(path)
    except OSError:
        return f"{path} missing"
    return f"{os.path.realpath(path)} {st.st_size} {st.st_mtime_ns}"


def key(library: str | None) -> str:
    """The cache key of a probe: the library named (DRJIT_LIBLLVM_PATH), or for Dr.Jit's own
    choice every libLLVM installed; each by its real path, size and modification time, with
    the Dr.Jit version (a newer Dr.Jit may run an older LLVM)."""
    drjit = _drjit_version()
    stamps = [_stamp(library)] if library else sorted({_stamp(p) for p in installed()})
    return f"drjit {drjit}; " + ("library " if library else "default of ") + "; ".join(stamps)


def _drjit_version() -> str:
    """The installed Dr.Jit's version from its dist-info folder's name, beside the package
    (importlib.metadata's scan of every distribution costs a first frame 40 ms); '?' when
    there is none to read."""
    spec = importlib.util.find_spec("drjit")
    if spec is None or not spec.submodule_search_locations:
        return "?"
    site = Path(next(iter(spec.submodule_search_locations))).parent
    found = sorted(site.glob("drjit-*.dist-info"))
    return found[-1].name[len("drjit-"):-len(".dist-info")] if found else "?"


def _read() -> dict:
    try:
        doc = json.loads(cache_file().read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    if not isinstance(doc, dict) or doc.get("schema") != SCHEMA:
        return {}
    verdicts = doc.get("verdicts")
    return verdicts if isinstance(verdicts, dict) else {}


def lookup(cache_key: str) -> tuple[bool, str] | None:
    entry = _read().get(cache_key)
    if not isinstance(entry, dict) or not isinstance(entry.get("works"), bool):
        return None
    return entry["works"], str(entry.get("said", ""))


def store(cache_key: str, verdict: tuple[bool, str]) -> None:
    """Keep a verdict; a cache folder that cannot be written only costs the next probe."""
    from diviseme.atomic import write_text

    verdicts = _read()
    verdicts.pop(cache_key, None)
    verdicts[cache_key] = {"works": verdict[0], "said": verdict[1]}
    kept = dict(list(verdicts.items())[-KEEP:])
    with contextlib.suppress(Exception):
        write_text(cache_file(), json.dumps({"schema": SCHEMA, "verdicts": kept}, indent=1) + "\n")
