"""Runs a checked manifest: skips current rows, builds the rest on a process pool, writes report.json."""

from __future__ import annotations

import contextlib
import datetime as dt
import json
import multiprocessing
import os
import signal
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path

from .. import __version__, interrupts
from ..atomic import remove_tree, write_text
from ..errors import DivisemeError, InputError, describe_os_error
from . import stages
from .lock import outdir_lock
from .manifest import Manifest, Row
from .row import Options, build_row, generate_hash, why_stale

REPORT_SCHEMA = "diviseme.BatchReport.1"
#: a pool that dies this many times (a crash in native code) fails the rows still in it
POOL_RETRIES = 2


@dataclass
class Job:
    """A row with its hash and whether it has to run."""

    row: Row
    hash: str
    reason: str | None  # None: current, skipped

    @property
    def runs(self) -> bool:
        return self.reason is not None

    @property
    def forced(self) -> bool:
        return self.reason == "forced"


@dataclass
class Report:
    """Every row's outcome in manifest order."""

    rows: list[dict] = field(default_factory=list)
    seconds: float = 0.0
    path: Path | None = None

    def count(self, status: str) -> int:
        return sum(1 for r in self.rows if r["status"] == status)

    @property
    def failed(self) -> int:
        return self.count("failed")


def select(manifest: Manifest, shard: tuple[int, int] | None = None) -> list[Row]:
    """The rows a run covers: all, or every K-th from the I-th for shard (I, K)."""
    rows = list(manifest.rows)
    if shard is None:
        return rows
    index, count = shard
    return rows[index - 1::count]


def plan(rows: list[Row], outdir: Path, options: Options, force: bool = False) -> list[Job]:
    """Hash every row and decide what runs; reads inputs and records, writes nothing."""
    jobs = []
    for row in rows:
        digest = generate_hash(row, outdir)
        reason = "forced" if force else why_stale(outdir / row.id, digest, options)
        jobs.append(Job(row, digest, reason))
    return jobs


def default_jobs() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def run_batch(manifest: Manifest, outdir: str | Path, options: Options | None = None, *,
              jobs: int | None = None, shard: tuple[int, int] | None = None,
              force: bool = False, progress=None) -> Report:
    """Build every stale row of ``manifest`` under ``outdir``; return (and write) the report."""
    options = options or Options()
    outdir = Path(outdir).resolve()
    if outdir.exists() and not outdir.is_dir():
        raise InputError("output exists and is not a folder", str(outdir))
    try:
        outdir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create the output folder: {exc.strerror}", str(outdir)) from None
    with outdir_lock(outdir, shard):
        return _run_locked(manifest, outdir, options, jobs, shard, force, progress)


def _run_locked(manifest: Manifest, outdir: Path, options: Options, jobs: int | None,
                shard: tuple[int, int] | None, force: bool, progress) -> Report:
    _clear_replaced(outdir)
    started = time.time()
    clock = time.perf_counter()
    planned = plan(select(manifest, shard), outdir, options, force)
    to_run = [j for j in planned if j.runs]
    results: dict[str, dict] = {}
    for job in planned:
        if not job.runs:
            results[job.row.id] = {"id": job.row.id, "row": job.row.number, "kind": job.row.kind,
                                   "status": "skipped", "error": None, "seconds": 0.0,
                                   "worker": None, "frames": None}
    if progress is not None:
        progress.start(len(planned), len(planned) - len(to_run))
    workers = min(jobs or default_jobs(), len(to_run))
    built: list[str] = []  # the rows finished, failed ones included
    failed: list[str] = []

    def counted() -> str:
        tail = f", {len(failed)} failed" if failed else ""
        return (f"{len(built) - len(failed)} of {len(to_run)} rows built{tail} "
                f"({len(planned) - len(to_run)} current)")

    def done(result: dict) -> None:
        results[result["id"]] = result
        built.append(result["id"])
        if result["status"] == "failed":
            failed.append(result["id"])
        interrupts.note(f"after row {result['id']}; {counted()}")
        if progress is not None:
            progress.row_done(result)

    interrupts.note(f"before the first row; {counted()}")
    abandoned: list[str] = []  # the rows in progress when an interrupt came
    try:
        if workers <= 1:
            if to_run:
                stages.warm_up()
            for job in to_run:
                interrupts.check()
                abandoned[:] = [job.row.id]
                with interrupts.on_stop_at_once(lambda job=job: _abandon(outdir, [job.row.id])):
                    result = build_row(job.row, outdir, options, job.hash, job.forced)
                abandoned.clear()
                done(result)
        else:
            _run_pool(to_run, outdir, options, workers, done, abandoned)
    except interrupts.Interrupted as stop:
        # the rows in progress are abandoned, their half-built folders removed; no report
        _abandon(outdir, abandoned)
        hashes = {j.row.id: j.hash for j in to_run}
        for row_id in list(abandoned):  # published just before the signal: whole, so built
            if why_stale(outdir / row_id, hashes[row_id], options) is None:
                abandoned.remove(row_id)
                if row_id not in built:
                    built.append(row_id)
        last = f"after row {built[-1]}" if built else "before the first row finished"
        gone = f", {', '.join(abandoned)} abandoned" if abandoned else ""
        raise interrupts.Interrupted(stop.signum, f"{last}{gone}; {counted()}") from None
    report = Report([results[j.row.id] for j in planned], time.perf_counter() - clock)
    name = "report.json" if shard is None else f"report.shard-{shard[0]}-of-{shard[1]}.json"
    report.path = outdir / name
    if report.path.is_symlink() or (report.path.exists() and not report.path.is_file()):
        raise DivisemeError("cannot write the batch report: something other than a file has "
                            "its name (move it away)", str(report.path))
    try:
        write_text(report.path, _report_json(report, manifest, outdir, started, workers, options))
    except OSError as exc:
        raise DivisemeError(f"cannot write the batch report: {describe_os_error(exc)}",
                            str(report.path)) from None
    if progress is not None:
        progress.finish(report)
    return report


def _clear_replaced(outdir: Path) -> None:
    """Old row folders a killed run had swapped out but not yet deleted are always garbage."""
    for stale in outdir.glob(".*+old*"):
        remove_tree(stale)


def _init_worker() -> None:
    # Ctrl-C reaches the whole process group; only the parent decides what to do with it.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    stages.warm_up()


def _run_pool(to_run: list[Job], outdir: Path, options: Options, workers: int, done,
              abandoned: list[str]) -> None:
    """Rows on a process pool; a dead pool is replaced, its unfinished rows tried again."""
    pending = list(to_run)
    attempts: dict[str, int] = {}
    context = multiprocessing.get_context("spawn")
    while pending:
        broken: list[Job] = []
        with ProcessPoolExecutor(max_workers=min(workers, len(pending)), mp_context=context,
                                 initializer=_init_worker) as pool:
            futures = {pool.submit(build_row, j.row, outdir, options, j.hash, j.forced): j
                       for j in pending}
            ids = [j.row.id for j in pending]

            def stop_workers(pool=pool, ids=ids):
                _stop_workers(pool, outdir, ids)

            with interrupts.on_stop_at_once(stop_workers):
                _collect(pool, futures, done, broken, stop_workers, abandoned)
        pending = []
        for job in broken:
            attempts[job.row.id] = attempts.get(job.row.id, 0) + 1
            if attempts[job.row.id] > POOL_RETRIES:
                done({"id": job.row.id, "row": job.row.number, "kind": job.row.kind,
                      "status": "failed", "seconds": 0.0, "worker": None, "frames": None,
                      "error": "the worker process died while building this row (a crash in "
                               "native code in this row or one running beside it)"})
            else:
                pending.append(job)


def _collect(pool, futures: dict, done, broken: list, stop_workers, abandoned: list) -> None:
    """Hand each finished row to ``done``; on an interrupt end the workers at once (their
    rows, listed in ``abandoned``, are given up) instead of waiting for the rows they build."""
    remaining = set(futures)
    try:
        while remaining:
            # a short wait: a signal's handler runs even when another thread took the signal
            finished, remaining = wait(remaining, timeout=0.5, return_when=FIRST_COMPLETED)
            for future in finished:
                job = futures[future]
                try:
                    done(future.result())
                except BrokenProcessPool:
                    broken.append(job)
    except BaseException:
        # the pool hands a row or so more than it has workers; those beyond never started
        abandoned[:] = [futures[f].row.id for f in futures if f.running()][:pool._max_workers]
        stop_workers()
        pool.shutdown(wait=False, cancel_futures=True)
        raise


def _stop_workers(pool, outdir: Path, row_ids: list[str]) -> None:
    """Kill the pool's worker processes and remove what the rows they built left half-made."""
    processes = list((getattr(pool, "_processes", None) or {}).values())
    for proc in processes:
        with contextlib.suppress(Exception):
            proc.kill()
    for proc in processes:
        with contextlib.suppress(Exception):
            proc.join(timeout=10)
    _abandon(outdir, row_ids)


def _abandon(outdir: Path, row_ids: list[str]) -> None:
    """A row stopped part-way leaves no half-built folder; one stopped between the two renames
    of its publishing gets its earlier complete folder back."""
    for row_id in row_ids:
        final = outdir / row_id
        if not os.path.lexists(final):
            olds = sorted(outdir.glob(f".{row_id}+old*"), key=lambda p: p.stat().st_mtime)
            if olds:
                with contextlib.suppress(OSError):
                    os.rename(olds[-1], final)
        for pattern in (f".{row_id}+tmp*", f".{row_id}+old*"):
            for stale in outdir.glob(pattern):
                remove_tree(stale)
        if final.is_dir() and not final.is_symlink():
            for pattern in (".*+tmp*", ".*+old*"):
                for stale in final.glob(pattern):
                    remove_tree(stale)


def _report_json(report: Report, manifest: Manifest, outdir: Path, started: float, workers: int,
                 options: Options) -> str:
    doc = {
        "schema": REPORT_SCHEMA,
        "version": __version__,
        "manifest": str(manifest.path),
        "outdir": str(outdir),
        "started": dt.datetime.fromtimestamp(started, dt.UTC).isoformat(timespec="seconds"),
        "seconds": round(report.seconds, 3),
        "workers": workers,
        "options": {"render": options.render, "frames": options.frames,
                    "validate": options.validate},
        "counts": {s: report.count(s) for s in ("ok", "skipped", "failed")},
        "rows": report.rows,
    }
    return json.dumps(doc, indent=1) + "\n"
