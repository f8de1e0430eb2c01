"""The frame writer: one write in flight beside the next render, errors raised in order."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import pytest

from diviseme.errors import RenderError
from diviseme.render.overlap import FrameWriter


def test_writes_run_beside_the_caller_one_at_a_time_and_finish_in_order():
    done, running, overlap = [], [], []
    lock = threading.Lock()

    def write(n):
        def run():
            with lock:
                running.append(n)
                overlap.append(len(running))
            time.sleep(0.05)
            with lock:
                running.remove(n)
            return Path(f"{n}.exr")
        return run

    with FrameWriter() as writer:
        t = time.perf_counter()
        writer.submit(write(1), done.append)
        assert time.perf_counter() - t < 0.04  # the caller goes on while frame 1 is written
        writer.submit(write(2), done.append)
        writer.submit(write(3), done.append)
    assert done == [Path("1.exr"), Path("2.exr"), Path("3.exr")]
    assert max(overlap) == 1


def test_a_failed_write_stops_the_loop_at_the_next_frame_with_its_own_error():
    def broken():
        raise RenderError("cannot write the frame: No space left on device", "out/a.1001.exr")

    done = []
    with pytest.raises(RenderError, match="No space left") as info:
        with FrameWriter() as writer:
            writer.submit(broken, done.append)
            writer.submit(lambda: Path("b.exr"), done.append)
    assert info.value.where == "out/a.1001.exr"
    assert done == []


def test_when_the_render_fails_the_pending_write_still_finishes_whole(tmp_path):
    target = tmp_path / "a.exr"

    def slow_write():
        time.sleep(0.05)
        target.write_bytes(b"frame")
        return target

    with pytest.raises(ValueError, match="render broke"):
        with FrameWriter() as writer:
            writer.submit(slow_write, lambda path: None)
            raise ValueError("render broke")
    assert target.read_bytes() == b"frame"
