"""When a Galil link's reader polls for the other side's next bytes instead of sleeping on them.

A controller's processor answers a command within microseconds because it never sleeps. A
thread that blocks in ``recv`` sleeps, and on a virtual machine whose idle CPUs halt to the
hypervisor (Linux's ``haltpoll`` governor with ``guest_halt_poll_ns`` 0, as on the project's
CI kind) every wake-up from that sleep costs tens of microseconds: a bare echo server that
spends 10 µs on each line answers three times more slowly than one that spends nothing
(docs/performance.md, issue 20). The emulator's interpreter and the driver each spend about
that much, so both ends of an emulated link would pay the wake-up on every command.

So a reader whose peer answered its last turn quickly — within :data:`WINDOW` — polls its
descriptor for up to that window after its own next turn, and only then blocks. The same
rule serves both ends: the emulator's readers after each reply (the client's next command is
due) and the driver after each command (the reply is due). A peer that takes longer than the
window — a host sending one command per 10 ms control cycle, a real controller across a
network — switches the poll off after one slow turn, and no reader ever polls a silent link
for longer than the window.

A peer in the same process is never polled for. It needs the interpreter lock that the
polling thread holds between two polls, so it could not answer until the poll ended, and
each of its turns would cost a whole window. The driver's links and the emulator's TCP
servers name their endpoints here (:func:`here`), so a link between two of them is known.
For a peer nobody named (a bare socket in a test, a pty), a poll that the window ends
without an answer backs off: the next one, two, four … up to :data:`MOST_SKIPPED` turns are
not polled for, until a poll catches its answer again.

Between two looks at its descriptor a poll yields its CPU, so it takes only what no other
runnable thread there wants: a run on the real-time clock beside it is not held back.
"""

from __future__ import annotations

import os
import select
import threading
import time
from collections.abc import Callable, Hashable

#: The longest a reader polls after its turn. A driver in a loop of commands sends its next
#: one, and the emulator answers, within a few tens of microseconds; this is several times
#: that, and far below a control cycle.
WINDOW = 200e-6
#: The most turns skipped after polls that caught nothing.
MOST_SKIPPED = 64

#: The TCP endpoints ``(host, port)`` of this process's own Galil servers and driver links.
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
    client may name itself only after the server has accepted it). With ``alone``, a turn is
    polled for only while the process runs no other thread.
    """

    def __init__(self, window: float = WINDOW, peer: Hashable | None = None,
                 alone: bool = False,
                 clock: Callable[[], float] = time.perf_counter) -> None:
        self.window = window
        self.peer = peer  #: the other end's address, if it may be in this process
        #: poll only while the process has no other thread (see :class:`ByteLink`'s use)
        self.alone = alone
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
        if self.alone and threading.active_count() > 1:
            return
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
