"""Keeping a long watch's memory flat: what one capture's analysis freed goes back.

After each capture the watch collects the garbage (reference cycles of the command's
objects) and asks glibc to return the free pages at the top of its heaps and in its
arenas to the system (``malloc_trim(0)``), so that the resident set stays that of one
capture however many have been analysed.  Nothing happens where ``malloc_trim`` does
not exist (not glibc).
"""

from __future__ import annotations

import gc


def release() -> None:
    """Collect garbage, then return free heap memory to the system (glibc)."""
    gc.collect()
    try:
        import ctypes

        ctypes.CDLL(None).malloc_trim(0)
    except (OSError, AttributeError):
        pass
