"""The cyclic garbage collector paused while a command starts up (issue 15).

Importing the project (pandas, numba, scipy) and loading its compiled functions creates some
190,000 objects that live as long as the process; the collector's passes over them, as they are
created, made up 0.25-0.5 of the 2.0-2.7 CPU s ``rehab run elbow-seeds`` spends on one core before it
forks its workers (``make bench-elbow`` prints both, on a loaded 2-core machine). The
command line pauses the collector when it starts (:func:`pause_collection`); the study engine
resumes it once the work starts (:func:`resume_collection`, before a process pool forks, with the
objects made so far frozen: never scanned again, by this process or by the forked workers,
which then also leave their inherited memory pages unwritten), and so does the command line when it
ends. Reference counting frees everything else as usual meanwhile; only garbage with reference cycles
waits. Nothing computed changes.

The command line also asks numpy, before it is imported, not to advise the kernel to back its large
arrays with transparent huge pages (:func:`no_huge_pages_for_numpy`, numpy's documented
``NUMPY_MADVISE_HUGEPAGE`` setting, unless the environment sets it): with the advice, a worker of a
cold elbow cohort took some 30,000 page faults per subject of seven recordings (the kernel zeroing
2 MiB pages for arrays that are allocated and freed again), without it about 2,000, and whole cohorts
used 3-6 % less CPU (docs/performance.md, issue 15). Where to put memory is all it changes.
"""

from __future__ import annotations

import gc
import os

__all__ = ["pause_collection", "resume_collection", "no_huge_pages_for_numpy"]

_PAUSED = False


def pause_collection() -> None:
    """Switch the cyclic collector off until :func:`resume_collection` (no-op if it is off already)."""
    global _PAUSED
    if gc.isenabled():
        gc.disable()
        _PAUSED = True


def resume_collection(*, freeze: bool = False) -> None:
    """Switch the collector back on if :func:`pause_collection` switched it off.

    ``freeze``: first move every object tracked so far to the permanent generation
    (:func:`gc.freeze`): the start-up's long-lived objects, which no later collection then scans.
    """
    global _PAUSED
    if _PAUSED:
        if freeze:
            gc.freeze()
        gc.enable()
        _PAUSED = False


def no_huge_pages_for_numpy() -> None:
    """``NUMPY_MADVISE_HUGEPAGE=0`` unless the environment sets it (read once, when numpy is imported:
    call this first; forked and spawned workers inherit it)."""
    os.environ.setdefault("NUMPY_MADVISE_HUGEPAGE", "0")
