"""A command's wall time, CPU time and peak resident memory as its own process, and the load."""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
from pathlib import Path

#: A child that runs the command, then prints its wall seconds, CPU seconds (user + system)
#: and peak RSS in KiB: the figures of that process alone, not of this benchmark.
_MEASURE = ("import resource, subprocess, sys, time; t = time.perf_counter(); "
            "subprocess.run(sys.argv[1:], check=True, stdout=subprocess.DEVNULL); "
            "w = time.perf_counter() - t; r = resource.getrusage(resource.RUSAGE_CHILDREN); "
            "print(w, r.ru_utime + r.ru_stime, r.ru_maxrss)")


def diviseme() -> str:
    return str(Path(sys.executable).with_name("diviseme"))


def environment() -> dict:
    """The environment of the measured runs: bytecode cached, as in an installed package.

    PYTHONDONTWRITEBYTECODE (set on some machines) would compile every module of an
    editable install at each start, a cost an installed wheel never pays.
    """
    env = dict(os.environ)
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    return env


def load() -> float:
    return os.getloadavg()[0]


def measure(argv: list[str], runs: int, warm: int = 1) -> dict:
    """Median, min and max of wall s, CPU s and peak MiB over ``runs`` runs (after ``warm``)."""
    env = environment()
    walls, cpus, peaks, loads = [], [], [], []
    for n in range(warm + runs):
        before = load()
        done = subprocess.run([sys.executable, "-c", _MEASURE, *argv], capture_output=True,
                              text=True, check=True, env=env)
        wall, cpu, kib = done.stdout.split()[-3:]
        if n >= warm:
            walls.append(float(wall))
            cpus.append(float(cpu))
            peaks.append(int(kib) / 1024)
            loads.append(max(before, load()))
    return {"runs": runs, "wall_s": statistics.median(walls), "wall_min_s": min(walls),
            "wall_max_s": max(walls), "cpu_s": statistics.median(cpus), "cpu_min_s": min(cpus),
            "cpu_max_s": max(cpus), "peak_mib": statistics.median(peaks),
            "peak_min_mib": min(peaks), "peak_max_mib": max(peaks),
            "load_min": min(loads), "load_max": max(loads)}


def line(label: str, f: dict, target: str = "") -> str:
    """One printed line of a measurement, with its spread and the load around it."""
    return (f"{label}: wall {f['wall_s']:.3f} s ({f['wall_min_s']:.3f}-{f['wall_max_s']:.3f}), "
            f"CPU {f['cpu_s']:.3f} s ({f['cpu_min_s']:.3f}-{f['cpu_max_s']:.3f}), peak RSS "
            f"{f['peak_mib']:.0f} MiB ({f['peak_min_mib']:.0f}-{f['peak_max_mib']:.0f}); median "
            f"of {f['runs']}, load average {f['load_min']:.1f}-{f['load_max']:.1f}"
            + (f" (target {target})" if target else ""))
