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
"""

from __future__ import annotations

import gc

__all__ = ["pause_collection", "resume_collection"]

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
