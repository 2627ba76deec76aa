"""The emulator's readers poll only for a client that answers quickly, and never for long.

The rule of :mod:`drivers.galil.turnaround`, on a real socket pair, with a stepped clock so
that no test depends on this machine's speed.
"""

from __future__ import annotations

import socket
from collections.abc import Iterator

import pytest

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


@pytest.fixture
def pair() -> Iterator[tuple[socket.socket, socket.socket]]:
    """The reader's end and the client's end of a connected socket pair."""
    a, b = socket.socketpair()
    try:
        yield a, b
    finally:
        a.close()
        b.close()


def _polled_reading(turn: Turnaround, clock: SteppedClock, reader: socket.socket) -> int:
    """Clock readings one ``before_read`` took after a reply: one per look at the socket."""
    turn.spoke()
    before = clock.readings
    turn.before_read(reader.fileno())
    return clock.readings - before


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


def test_a_poll_on_a_silent_link_ends_at_its_window(pair) -> None:
    clock = SteppedClock(10e-6)
    turn = Turnaround(window=200e-6, clock=clock)
    turn.polling = True
    # one reading per look: 20 looks fill the 200 µs window, and then it stops
    assert _polled_reading(turn, clock, pair[0]) <= 21
    turn.after_read()
    assert not turn.polling  # the client was slower than the window


def test_a_poll_ends_as_soon_as_the_command_is_there(pair) -> None:
    reader, client = pair
    clock = SteppedClock(1e-6)
    turn = Turnaround(window=200e-6, clock=clock)
    turn.polling = True
    client.sendall(b"MG _TPA\r")
    assert _polled_reading(turn, clock, reader) == 1
    assert reader.recv(64) == b"MG _TPA\r"
    turn.after_read()
    assert turn.polling


def test_without_a_reply_there_is_no_poll(pair) -> None:
    clock = SteppedClock(10e-6)
    turn = Turnaround(clock=clock)
    turn.polling = True
    before = clock.readings
    turn.before_read(pair[0].fileno())  # nothing was answered: block at once, as before
    assert clock.readings == before


def test_polls_that_catch_nothing_back_off(pair) -> None:
    """A client that cannot answer while this end polls (one in this process) costs few windows."""
    clock = SteppedClock(10e-6)
    turn = Turnaround(window=200e-6, clock=clock)
    turn.polling = True
    polled = []
    for _ in range(200):
        polled.append(_polled_reading(turn, clock, pair[0]) > 1)
        clock.now += 1e-6  # the client answers at once after the poll: a quick turn
        turn.after_read()
    # 1 + 2 + 4 + … up to 64 skipped turns between the polls
    assert 5 <= sum(polled) <= 10
    assert turn.polling  # the client itself is quick


def test_a_client_in_this_process_is_never_polled_for(pair) -> None:
    clock = SteppedClock(10e-6)
    turn = Turnaround(window=200e-6, peer=("127.0.0.1", 5), clock=clock)
    turn.polling = True
    turnaround.here(("127.0.0.1", 5))
    try:
        assert _polled_reading(turn, clock, pair[0]) == 0
    finally:
        turnaround.gone(("127.0.0.1", 5))
    assert _polled_reading(turn, clock, pair[0]) > 1  # the same address elsewhere is polled for


def test_the_driver_names_its_endpoint(galil) -> None:
    """An in-process server that polls sees that this driver shares its interpreter."""
    link = galil._link
    assert link._endpoint in turnaround._HERE
    galil.close()
    assert link._endpoint not in turnaround._HERE
