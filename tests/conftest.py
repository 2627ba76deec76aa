"""Shared fixtures: every server a test needs is started here, on 127.0.0.1 only."""

from __future__ import annotations

import pytest

from drivers.clock import LockstepClock
from drivers.galil import Galil
from emulators.galil import DMC4030, GalilServer, PtyServer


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
