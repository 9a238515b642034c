"""execute's warm-up hook: called once per process, in the parent, before a local pool forks (issue 15)."""

from __future__ import annotations

import os
import sys

import pytest

from pipeline import engine
from pipeline.engine import EngineOptions, execute

CALLS: list[int] = []


def _warm_up() -> None:
    CALLS.append(os.getpid())


def _pid_and_warm(_task) -> tuple[int, bool]:
    """The worker's pid, and whether it inherited the parent's warmed-up state."""
    return os.getpid(), bool(CALLS)


@pytest.fixture(autouse=True)
def _fresh():
    CALLS.clear()
    engine._WARMED_UP.clear()
    yield
    CALLS.clear()
    engine._WARMED_UP.clear()


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the hook runs before forked pools only")
def test_warm_up_runs_once_in_the_parent_and_the_forked_workers_inherit_it(monkeypatch):
    # A pytest-xdist worker runs a second thread (execnet's), so start_method() would say spawn;
    # the pools here fork anyway (the test's tasks hold no lock a fork could copy).
    monkeypatch.setattr(engine, "start_method", lambda: "fork")
    options = EngineOptions(jobs=2, progress=False)
    first = execute(_pid_and_warm, range(4), options=options, desc="t", warm_up=_warm_up)
    execute(_pid_and_warm, range(4), options=options, desc="t", warm_up=_warm_up)
    assert CALLS == [os.getpid()]  # once, here, for both pools
    assert all(warm for _, warm in first) and all(pid != os.getpid() for pid, _ in first)


def test_no_warm_up_without_a_pool():
    assert execute(_pid_and_warm, range(3), options=EngineOptions(jobs=1, progress=False), desc="t",
                   warm_up=_warm_up) == [(os.getpid(), False)] * 3
    assert execute(_pid_and_warm, [0], options=EngineOptions(jobs=2, progress=False), desc="t",
                   warm_up=_warm_up) == [(os.getpid(), False)]
    assert CALLS == []


def _collector_on(_task) -> bool:
    import gc

    return gc.isenabled()


def test_the_collector_paused_at_start_up_runs_again_once_the_work_starts(monkeypatch):
    import gc

    from rehab_core.startup import pause_collection, resume_collection

    monkeypatch.setattr(engine, "start_method", lambda: "fork")
    frozen = gc.get_freeze_count()
    try:
        pause_collection()
        assert not gc.isenabled()
        # the warm-up still runs paused; the forked workers and this process collect again
        on = execute(_collector_on, range(3), options=EngineOptions(jobs=2, progress=False), desc="t",
                     warm_up=lambda: CALLS.append(int(gc.isenabled())))
        assert CALLS == [0] and on == [True] * 3 and gc.isenabled()
        assert gc.get_freeze_count() > frozen  # the start-up's objects were frozen before the fork
    finally:
        gc.unfreeze()
        resume_collection()
        gc.enable()


def test_the_command_line_leaves_the_collector_on_even_when_the_command_fails(tmp_path):
    import gc

    from pipeline import cli

    assert gc.isenabled()
    assert cli.main(["info", str(tmp_path / "missing.mcap")]) == 2
    assert gc.isenabled()
