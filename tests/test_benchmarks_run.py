"""benchmarks/run.py gives each benchmark its own defaults, never run.py's command line."""

from __future__ import annotations

import importlib.util
import sys
import types
from pathlib import Path

RUN = Path(__file__).resolve().parent.parent / "benchmarks" / "run.py"


def _runner():
    spec = importlib.util.spec_from_file_location("bench_runner", RUN)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_a_benchmark_that_parses_arguments_gets_none_of_run_pys(monkeypatch):
    import argparse

    def main(argv=None):
        p = argparse.ArgumentParser()
        p.add_argument("--frames", type=int, default=8)
        return {"frames": p.parse_args(argv).frames}

    bench = types.SimpleNamespace(main=main)
    monkeypatch.setattr(sys, "argv", ["benchmarks/run.py", "--only", "render"])
    assert _runner()._call(bench) == {"frames": 8}


def test_a_benchmark_without_arguments_is_called_plainly():
    bench = types.SimpleNamespace(main=lambda: {"s": 1.5})
    assert _runner()._call(bench) == {"s": 1.5}
    assert _runner()._call(types.SimpleNamespace(main=lambda: None)) == {}
