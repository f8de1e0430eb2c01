"""Run every benchmarks/bench_*.py (its ``main()``) and print a summary of the figures.

usage: python benchmarks/run.py [--only NAME ...] [--json OUT.json]

NAME is a benchmark's file name without ``bench_`` and ``.py`` (``generator`` for
bench_generator.py). Each benchmark prints its own lines; the summary lists the numeric
figures its ``main()`` returned, flattened to dotted keys.
"""

from __future__ import annotations

import argparse
import importlib.util
import inspect
import json
import os
import platform
import sys
import time
import traceback
from pathlib import Path

HERE = Path(__file__).resolve().parent


def discover(only: list[str] | None = None) -> list[Path]:
    found = sorted(HERE.glob("bench_*.py"))
    if not only:
        return found
    names = {p.stem[len("bench_"):]: p for p in found}
    missing = [n for n in only if n not in names]
    if missing:
        raise SystemExit(f"run.py: no benchmark named {', '.join(missing)}; "
                         f"known: {', '.join(names) or 'none'}")
    return [names[n] for n in only]


def _load(path: Path):
    spec = importlib.util.spec_from_file_location(f"benchmarks.{path.stem}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _call(module) -> dict:
    """A benchmark's ``main()`` with its own defaults: one that parses arguments gets none,
    never run.py's own command line."""
    main = module.main
    if "argv" in inspect.signature(main).parameters:
        return main([]) or {}
    return main() or {}


def _flatten(prefix: str, value, out: dict) -> None:
    if isinstance(value, dict):
        for k, v in value.items():
            _flatten(f"{prefix}.{k}" if prefix else str(k), v, out)
    elif isinstance(value, (int, float)) and not isinstance(value, bool):
        out[prefix] = value


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="benchmarks/run.py", description=__doc__.strip().splitlines()[0])
    p.add_argument("--only", action="append", metavar="NAME", help="run only this benchmark")
    p.add_argument("--json", metavar="OUT", help="also write all figures to this JSON file")
    args = p.parse_args(argv)
    machine = f"{platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}"
    print(f"machine: {platform.node()} ({machine})")
    results: dict[str, dict] = {}
    failed: list[str] = []
    for path in discover(args.only):
        name = path.stem[len("bench_"):]
        print(f"\n== {name} ({path.name}) ==")
        started = time.perf_counter()
        try:
            figures = _call(_load(path))
        except Exception:  # a broken benchmark is reported, the others still run
            traceback.print_exc()
            failed.append(name)
            continue
        results[name] = figures
        print(f"-- {name}: {time.perf_counter() - started:.1f} s")
    print("\n== summary ==")
    for name, figures in results.items():
        flat: dict = {}
        _flatten("", figures, flat)
        for key, value in flat.items():
            print(f"{name}.{key} = {value:g}")
    if args.json:
        from diviseme.atomic import write_text

        write_text(args.json, json.dumps({"machine": machine, "results": results}, indent=1))
    if failed:
        print(f"failed: {', '.join(failed)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
