"""Render progress: a tqdm bar on a terminal, one whole line a frame in a log, none when quiet."""

from __future__ import annotations

import io

from diviseme.render.frames import Progress


class _Terminal(io.StringIO):
    def isatty(self):
        return True


def test_when_output_is_a_terminal_then_a_bar_counts_the_frames():
    stream = _Terminal()
    progress = Progress(3, stream=stream)
    for frame in (1001, 1002, 1003):
        progress.step(frame, 0.5, ", kernels 0 compiled / 11 reused")
    text = stream.getvalue()
    assert text.startswith("\rdiviseme render:   0%|") and "0/3 [" in text
    assert "100%|" in text and "3/3 [" in text and "frame 1003, kernels 0 compiled" in text
    assert text.endswith("]\n")  # closed, left on screen


def test_when_output_is_a_log_then_each_frame_is_one_line_without_carriage_returns():
    stream = io.StringIO()
    progress = Progress(3, stream=stream)
    for frame, seconds in ((1001, 3.0), (1002, 1.0), (1003, 1.0)):
        progress.step(frame, seconds)
    lines = stream.getvalue().splitlines()
    assert "\r" not in stream.getvalue() and len(lines) == 3
    # the first frame (kernel compilation) is left out of the per-frame figure
    assert lines[1] == "frame 1002 (2/3) 1.00 s, 1.00 s/frame, 0:01 left"
    assert lines[2] == "frame 1003 (3/3) 1.00 s, 1.00 s/frame, 0:00 left"


def test_when_quiet_then_nothing_is_written():
    stream = _Terminal()
    progress = Progress(2, quiet=True, stream=stream)
    progress.step(1001, 1.0)
    assert stream.getvalue() == "" and progress.done == 1
