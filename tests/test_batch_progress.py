"""Batch progress: a live line on a terminal, log lines elsewhere, JSON lines on request."""

from __future__ import annotations

import io
import json

from diviseme.batch.progress import Progress
from diviseme.batch.runner import Report

ROWS = [{"id": "a", "row": 1, "status": "ok", "seconds": 0.5, "error": None, "worker": 7},
        {"id": "b", "row": 2, "status": "failed", "seconds": 0.25, "error": "bad phoneme", "worker": 7}]


class _Terminal(io.StringIO):
    def isatty(self):
        return True


def _run(stream, mode="auto"):
    progress = Progress(stream, mode)
    progress.start(3, 1)
    for row in ROWS:
        progress.row_done(row)
    progress.finish(Report(ROWS + [{"status": "skipped"}], 1.5))
    return stream.getvalue()


def test_when_output_is_not_a_terminal_then_each_row_is_a_plain_log_line():
    lines = _run(io.StringIO()).splitlines()
    assert len(lines) == 3 and "\r" not in "".join(lines)
    assert lines[0].endswith("diviseme batch: 3 rows: 2 to build, 1 current (skipped)")
    assert "[2/3] a ok 0.50s | 2/3 done, 0 failed, 1 skipped" in lines[1]
    assert "[3/3] b failed 0.25s: bad phoneme | 3/3 done, 1 failed, 1 skipped" in lines[2]
    assert "rows/s" in lines[2] and "left" in lines[2]


def test_when_output_is_a_terminal_then_a_tqdm_bar_is_redrawn_and_failures_print_above_it():
    text = _run(_Terminal())
    assert "\rdiviseme batch:  33%|" in text and "1/3 [" in text  # starts at the skipped row
    assert "\rdiviseme batch: row 2 b: failed: bad phoneme\n" in text
    assert "2/3 [" in text and "0 failed, 1 skipped]" in text
    assert text.endswith("\r") and text.rstrip("\r ").endswith("]")  # cleared for the summary


def test_when_log_json_then_every_event_is_one_json_object():
    events = [json.loads(line) for line in _run(io.StringIO(), "json").splitlines()]
    assert [e["event"] for e in events] == ["start", "row", "row", "end"]
    assert events[0]["to_run"] == 2
    assert (events[2]["id"], events[2]["status"], events[2]["error"]) == ("b", "failed", "bad phoneme")
    assert (events[2]["done"], events[2]["total"], events[2]["failed"]) == (3, 3, 1)
    assert events[3]["failed"] == 1 and events[3]["skipped"] == 1
