"""When a link's reader polls for the client's next command instead of sleeping on it.

A controller's processor answers a command within microseconds because it never sleeps.
An emulator thread that blocks in ``recv`` after every reply sleeps, and on a virtual
machine whose idle CPUs halt to the hypervisor (Linux's ``haltpoll`` governor with
``guest_halt_poll_ns`` 0, as on the project's CI kind) every wake-up from that sleep costs
tens of microseconds: a bare echo server that spends 10 µs on each line answers three
times more slowly than one that spends nothing, and the interpreter's own 10 µs put the
emulator there (see docs/performance.md, issue 20).

So a reader whose client answered the last reply quickly — within :data:`WINDOW` — polls its
descriptor for up to that window after the next reply, and only then blocks. A client that
sends one command per control cycle (10 ms and more apart) never meets a poll after its
first slow turnaround; a client in a tight command loop keeps its reader awake while it talks,
and every poll ends at its window, so no reader ever polls a silent link.
"""

from __future__ import annotations

import select
import time
from collections.abc import Callable

#: The longest a reader polls after a reply. A driver in a loop of commands sends its next one
#: within a few tens of microseconds of the reply; twice the slowest of those seen on the CI
#: kind, and far below a control cycle.
WINDOW = 200e-6


class Turnaround:
    """One link's rule for polling before a blocking read (see the module docstring).

    ``replied`` after sending a reply, ``before_read`` just before the blocking read,
    ``after_read`` when it returned; the reader's own read stays what it was.
    """

    def __init__(self, window: float = WINDOW,
                 clock: Callable[[], float] = time.perf_counter) -> None:
        self.window = window
        self._clock = clock
        self.polling = False  #: whether the next read is polled for first
        self._replied_at: float | None = None

    def replied(self) -> None:
        """A reply went out: the next read is the client's turnaround."""
        self._replied_at = self._clock()

    def before_read(self, fd: int) -> None:
        """Poll ``fd`` until it is readable or the window since the reply has passed."""
        since = self._replied_at
        if not self.polling or since is None:
            return
        end = since + self.window
        while self._clock() < end:
            if select.select([fd], [], [], 0)[0]:
                return

    def after_read(self) -> None:
        """The read returned: poll next time only if the client answered within the window."""
        if self._replied_at is not None:
            self.polling = self._clock() - self._replied_at <= self.window
            self._replied_at = None
