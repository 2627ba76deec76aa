"""The emulator's readers poll only for a client that answers quickly, and never for long.

The rule of :mod:`emulators.galil.turnaround`, on a real socket pair, with a stepped clock so
that no test depends on this machine's speed.
"""

from __future__ import annotations

import socket

from drivers.galil import turnaround
from drivers.galil.turnaround import Turnaround


class SteppedClock:
    """A clock that moves ``step`` seconds on every reading."""

    def __init__(self, step: float) -> None:
        self.now, self.step, self.readings = 0.0, step, 0

    def __call__(self) -> float:
        self.now += self.step
        self.readings += 1
        return self.now


def test_a_quick_client_is_polled_for_and_a_slow_one_is_not() -> None:
    clock = SteppedClock(10e-6)
    turn = Turnaround(window=200e-6, clock=clock)
    assert not turn.polling  # a new link blocks on its first read
    turn.spoke()
    turn.after_read()  # the next command came 10 µs after the reply
    assert turn.polling
    turn.spoke()
    clock.now += 0.010  # a command per 10 ms control cycle
    turn.after_read()
    assert not turn.polling
    # A read that was not preceded by a reply (the link's first) changes nothing.
    turn.after_read()
    assert not turn.polling


def test_a_poll_on_a_silent_link_ends_at_its_window() -> None:
    a, b = socket.socketpair()
    try:
        clock = SteppedClock(10e-6)
        turn = Turnaround(window=200e-6, clock=clock)
        turn.polling = True
        turn.spoke()
        before = clock.readings
        turn.before_read(a.fileno())
        # one reading per poll: 20 polls fill the 200 µs window, and then it stops
        assert clock.readings - before <= 21
        turn.after_read()
        assert not turn.polling  # the client was slower than the window
    finally:
        a.close()
        b.close()


def test_a_poll_ends_as_soon_as_the_command_is_there() -> None:
    a, b = socket.socketpair()
    try:
        clock = SteppedClock(1e-6)
        turn = Turnaround(window=200e-6, clock=clock)
        turn.polling = True
        turn.spoke()
        b.sendall(b"MG _TPA\r")
        before = clock.readings
        turn.before_read(a.fileno())
        assert clock.readings - before == 1
        assert a.recv(64) == b"MG _TPA\r"
        turn.after_read()
        assert turn.polling
    finally:
        a.close()
        b.close()


def test_without_a_reply_there_is_no_poll() -> None:
    a, b = socket.socketpair()
    try:
        clock = SteppedClock(10e-6)
        turn = Turnaround(clock=clock)
        turn.polling = True
        before = clock.readings
        turn.before_read(a.fileno())  # nothing was answered: block at once, as before
        assert clock.readings == before
    finally:
        a.close()
        b.close()


def test_polls_that_catch_nothing_back_off() -> None:
    """A peer that cannot answer while this end polls (one in this process) costs few windows."""
    a, b = socket.socketpair()
    try:
        clock = SteppedClock(10e-6)
        turn = Turnaround(window=200e-6, clock=clock)
        turn.polling = True
        polled = []
        for _ in range(200):
            turn.spoke()
            before = clock.readings
            turn.before_read(a.fileno())
            polled.append(clock.readings - before > 1)
            clock.now += 1e-6  # the peer answers at once after the poll: a quick turn
            turn.after_read()
        # 1 + 2 + 4 + … up to 64 skipped turns between the polls
        assert 5 <= sum(polled) <= 10
        assert turn.polling  # the peer itself is quick
    finally:
        a.close()
        b.close()


def test_a_peer_in_this_process_is_never_polled_for() -> None:
    a, b = socket.socketpair()
    try:
        clock = SteppedClock(10e-6)
        turn = Turnaround(window=200e-6, peer=("127.0.0.1", 5), clock=clock)
        turn.polling = True
        turnaround.here(("127.0.0.1", 5))
        try:
            turn.spoke()
            before = clock.readings
            turn.before_read(a.fileno())
            assert clock.readings == before
        finally:
            turnaround.gone(("127.0.0.1", 5))
        turn.spoke()
        before = clock.readings
        turn.before_read(a.fileno())
        assert clock.readings - before > 1  # the same peer elsewhere is polled for
    finally:
        a.close()
        b.close()


def test_the_driver_and_the_server_name_their_endpoints(server, galil) -> None:
    """An in-process driver on an in-process server: each knows the other is here."""
    link = galil._link
    assert (server.host, server.port) in turnaround._HERE
    assert link._endpoint in turnaround._HERE
    galil.close()
    assert link._endpoint not in turnaround._HERE

