"""When the emulator's reader polls for a client's next command instead of sleeping on it.

A controller's processor answers a command within microseconds because it never sleeps. A
thread that blocks in ``recv`` sleeps, and on a virtual machine whose idle CPUs halt to the
hypervisor (Linux's ``haltpoll`` governor with ``guest_halt_poll_ns`` 0, as on the project's
CI kind) every wake-up from that sleep costs tens of microseconds: a bare echo server that
spends 10 µs on each line answers three times more slowly than one that spends nothing
(docs/performance.md, issue 20). The emulator's interpreter spends about that much on a
command, so it paid the wake-up on every one.

So a reader whose client answered its last reply quickly — within :data:`WINDOW` — polls
its descriptor for up to that window after its next reply, and only then blocks. A client
that takes longer than the window — a bridge sending one command per 10 ms control cycle —
switches the poll off after one slow turn, and no reader ever polls a silent link for
longer than the window. Between two looks at its descriptor a poll yields its CPU.

Only ``hil emulate galil`` polls (``GalilServer(poll=True)``), where clients of every kind
talk to a bare controller. Not a stand's controller, whose process runs the physics and the
cards in real time; and not the driver, which runs beside a bridge's real-time threads. Full
suites with the driver polling each lost a real-time test to a stall of about a second
(docs/performance.md); later ones without it did too, so the cause is open, and the driver
stays the cautious way.

A client in the same process is never polled for. It needs the interpreter lock that the
polling thread holds between two looks, so it could not answer until the poll ended. The
driver's links name their endpoints here (:func:`here`).
For a client nobody named (a bare socket in a test, a pty), a poll that the window ends
without an answer backs off: the next one, two, four … up to :data:`MOST_SKIPPED` turns are
not polled for, until a poll catches its answer again.
"""

from __future__ import annotations

import os
import select
import time
from collections.abc import Callable, Hashable

#: The longest a reader polls after its reply. A driver in a loop of commands sends its next
#: one within a few tens of microseconds; this is several times that, and far below a
#: control cycle.
WINDOW = 200e-6
#: The most turns skipped after polls that caught nothing.
MOST_SKIPPED = 64

#: The TCP endpoints ``(host, port)`` of this process's own driver links.
_HERE: set[Hashable] = set()


def here(endpoint: Hashable) -> None:
    """``endpoint`` (a socket's own address) belongs to this process until :func:`gone`."""
    _HERE.add(endpoint)


def gone(endpoint: Hashable) -> None:
    """``endpoint`` is closed."""
    _HERE.discard(endpoint)


class Turnaround:
    """One end's rule for polling before a blocking read (see the module docstring).

    ``spoke`` when this end has sent its turn, ``before_read`` just before the blocking read,
    ``after_read`` when it returned; the read itself stays what it was. ``peer``, the other
    end's TCP address, is checked against this process's own endpoints on every turn (a
    client may name itself only after the server has accepted it).
    """

    def __init__(self, window: float = WINDOW, peer: Hashable | None = None,
                 clock: Callable[[], float] = time.perf_counter) -> None:
        self.window = window
        self.peer = peer  #: the other end's address, if it may be in this process
        self._clock = clock
        self.polling = False  #: whether the peer answered its last turn within the window
        self._spoke_at: float | None = None
        self._polled = False  # whether this turn's read was polled for
        self._backoff = 0  # turns skipped after the last poll that caught nothing
        self._skip = 0  # turns still to skip

    def spoke(self) -> None:
        """This end's turn went out: what is read next is the peer's answer."""
        self._spoke_at = self._clock()

    def before_read(self, fd: int) -> None:
        """Poll ``fd`` until it is readable or the window since this end spoke has passed."""
        since = self._spoke_at
        self._polled = False
        if not self.polling or since is None:
            return
        if self._skip:
            self._skip -= 1
            return
        if self.peer is not None and self.peer in _HERE:
            return  # the peer shares this interpreter's lock: let it run instead
        self._polled = True
        end = since + self.window
        while self._clock() < end:
            if select.select([fd], [], [], 0)[0]:
                return
            os.sched_yield()  # a poll takes only what no other runnable thread wants

    def after_read(self) -> None:
        """The read returned: poll next time only if the peer answered within the window."""
        if self._spoke_at is None:
            return
        quick = self._clock() - self._spoke_at <= self.window
        if self._polled:
            if quick:
                self._backoff = 0
            else:
                self._backoff = min(max(1, 2 * self._backoff), MOST_SKIPPED)
                self._skip = self._backoff
        self.polling = quick
        self._spoke_at = None
