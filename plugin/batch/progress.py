"""Batch progress: a tqdm bar on a terminal, plain log lines elsewhere (tqdm redraws with
carriage returns, which a log file keeps as noise), JSON lines with --log-json."""

from __future__ import annotations

import datetime as dt
import json
import sys
import time


def _clock(seconds: float | None) -> str:
    if seconds is None:
        return "--:--"
    seconds = int(round(seconds))
    hours, rest = divmod(seconds, 3600)
    return f"{hours}:{rest // 60:02d}:{rest % 60:02d}" if hours else f"{rest // 60}:{rest % 60:02d}"


class Progress:
    """Counts rows as they finish and says so in the form the output stream suits.

    ``mode``: ``auto`` (a live line on a terminal, else log lines), ``tty``, ``plain``,
    ``json`` or ``quiet`` (failures and the end only).
    """

    def __init__(self, stream=None, mode: str = "auto", name: str = "diviseme batch"):
        self.stream = stream or sys.stderr
        if mode == "auto":
            mode = "tty" if getattr(self.stream, "isatty", lambda: False)() else "plain"
        self.mode = mode
        self.name = name
        self.total = self.skipped = self.ok = self.failed = 0
        self._t0 = time.perf_counter()
        self._bar = None  # tqdm's bar, on a terminal

    # -- figures -------------------------------------------------------------------------
    @property
    def built(self) -> int:
        return self.ok + self.failed

    @property
    def done(self) -> int:
        return self.built + self.skipped

    def rate(self) -> float | None:
        elapsed = time.perf_counter() - self._t0
        return self.built / elapsed if self.built and elapsed > 0 else None

    def eta(self) -> float | None:
        rate = self.rate()
        return (self.total - self.done) / rate if rate else None

    # -- events --------------------------------------------------------------------------
    def start(self, total: int, skipped: int) -> None:
        self.total, self.skipped = total, skipped
        self._t0 = time.perf_counter()
        to_run = total - skipped
        if self.mode == "json":
            self._json({"event": "start", "rows": total, "to_run": to_run, "skipped": skipped})
        elif self.mode != "quiet":
            self._line(f"{total} rows: {to_run} to build, {skipped} current (skipped)")
        if self.mode == "tty":
            from tqdm import tqdm

            self._bar = tqdm(total=total, initial=skipped, file=self.stream, desc=self.name,
                             unit="row", leave=False, dynamic_ncols=True)

    def row_done(self, result: dict) -> None:
        if result["status"] == "failed":
            self.failed += 1
        else:
            self.ok += 1
        if self.mode == "json":
            self._json({"event": "row", **{k: result.get(k) for k in
                                            ("id", "row", "status", "seconds", "error", "worker")},
                        **self._figures()})
        elif self.mode == "tty":
            if result["status"] == "failed":  # above the bar, which tqdm redraws below it
                self._bar.write(f"{self.name}: row {result['row']} {result['id']}: failed: "
                                f"{result['error']}", file=self.stream)
            self._bar.set_postfix_str(f"{self.failed} failed, {self.skipped} skipped",
                                      refresh=False)
            self._bar.update(1)
        elif self.mode == "plain" or result["status"] == "failed":
            tail = f": {result['error']}" if result["status"] == "failed" else ""
            self._line(f"[{self.done}/{self.total}] {result['id']} {result['status']} "
                       f"{result['seconds']:.2f}s{tail} | {self._status()}")

    def finish(self, report) -> None:
        """The end; the command prints the row-by-row summary itself."""
        if self.mode == "tty":
            self._bar.close()  # leave=False: the bar goes, the summary follows
        elif self.mode == "json":
            self._json({"event": "end", "ok": report.count("ok"), "skipped": report.count("skipped"),
                        "failed": report.failed, "seconds": round(report.seconds, 3),
                        "report": str(report.path) if report.path else None})

    # -- output --------------------------------------------------------------------------
    def _figures(self) -> dict:
        rate = self.rate()
        eta = self.eta()
        return {"done": self.done, "total": self.total, "ok": self.ok, "failed": self.failed,
                "skipped": self.skipped, "rate": round(rate, 3) if rate else None,
                "eta_s": round(eta, 1) if eta is not None else None}

    def _status(self) -> str:
        rate = self.rate()
        rate_text = f"{rate:.1f} rows/s" if rate else "-- rows/s"
        return (f"{self.done}/{self.total} done, {self.failed} failed, {self.skipped} skipped, "
                f"{rate_text}, {_clock(self.eta())} left")

    def _line(self, text: str) -> None:
        stamp = dt.datetime.now().strftime("%H:%M:%S")
        prefix = "" if self.mode == "tty" else f"{stamp} "
        self.stream.write(f"{prefix}{self.name}: {text}\n")
        self.stream.flush()

    def _json(self, doc: dict) -> None:
        doc = {"time": dt.datetime.now(dt.UTC).isoformat(timespec="milliseconds"), **doc}
        self.stream.write(json.dumps(doc) + "\n")
        self.stream.flush()
