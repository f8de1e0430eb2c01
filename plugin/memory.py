"""Freed memory handed back to the system between a command's steps, so their peaks do not add up."""

from __future__ import annotations

__all__ = ["trim_heap"]


def trim_heap() -> None:
    """Give the memory freed so far back to the system, where the C allocator holds on to it.

    glibc serves temporaries of a size it has seen freed from its heap instead of fresh
    pages, and keeps the heap's free space: without the trim, what reading a long take or
    an hour of phonemes freed would stay resident while USD loads to write the shot.
    """
    try:
        import ctypes

        ctypes.CDLL(None).malloc_trim(0)
    except (OSError, AttributeError):  # not glibc: nothing to trim this way
        pass
