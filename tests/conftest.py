"""Shared fixtures: every server a test needs is started here, on 127.0.0.1 only."""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

import pytest

from drivers.clock import LockstepClock
from drivers.galil import Galil
from emulators.galil import DMC4030, GalilServer, PtyServer


def pytest_configure(config) -> None:
    """Under pytest-xdist each worker gets a temporary folder of its own (its tests' and
    their subprocesses' temporary files), so one worker's end-of-suite check for files left
    behind never sees another worker's tests at work."""
    worker = os.environ.get("PYTEST_XDIST_WORKER")
    if not worker:
        # the compiled code built and cached once, before any worker starts: in a fresh
        # clone two workers compiling it at once starved the first real-time tests
        import drivers
        from emulators.warm import warm_up

        warm_up()
        drivers.warm_up()
    if worker:
        folder = Path(tempfile.gettempdir()) / f"hil-tests-{worker}-{os.getpid()}"
        folder.mkdir(exist_ok=True)
        os.environ["TMPDIR"] = str(folder)
        tempfile.tempdir = str(folder)
        config._hil_worker_temp = folder


def pytest_collection_modifyitems(config, items) -> None:
    """The tests that declare a long timeout go first (in their order), the rest after: the
    workers then start the long lockstep runs at once and fill the gaps with short tests,
    where a long run drawn last kept one worker busy after the other had finished."""
    def budget(item) -> float:
        mark = item.get_closest_marker("timeout")
        return float(mark.args[0]) if mark and mark.args else 0.0

    items.sort(key=lambda item: -min(budget(item), 400.0) if budget(item) >= 300 else 0.0)


def pytest_unconfigure(config) -> None:
    folder = getattr(config, "_hil_worker_temp", None)
    if folder is not None:
        tempfile.tempdir = None
        shutil.rmtree(folder, ignore_errors=True)


@pytest.fixture
def controller() -> DMC4030:
    return DMC4030()


@pytest.fixture
def clock(controller: DMC4030) -> LockstepClock:
    c = LockstepClock()
    c.attach(controller)
    return c


@pytest.fixture
def server(controller: DMC4030):
    srv = GalilServer(controller, host="127.0.0.1", port=0)
    yield srv
    srv.close()


@pytest.fixture
def pty_server(controller: DMC4030):
    srv = PtyServer(controller)
    yield srv
    srv.close()


@pytest.fixture
def galil(server: GalilServer):
    g = Galil.open(server.url, timeout=2.0)
    yield g
    g.close()


@pytest.fixture(scope="session", autouse=True)
def nothing_left_behind():
    """After the whole suite: no process the tests started is still running (a spawned
    stand, a TDMS writer, a bridge) and no temporary file was left in the temp folder."""
    from stand_process import Leftovers

    snapshot = Leftovers()
    yield
    snapshot.check(grace=20.0)
