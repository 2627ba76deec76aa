"""The one way out of a run.

Every end — planned, tripped, signalled or failed — stops the stand the same way, and the exit
status says which kind of end it was.

Why one place: a bridge that stops the stand on a safety trip but not on Ctrl-C, a full disk
or a bug in the recorder leaves a real load pushing against a real actuator. So the signals
(SIGINT, SIGTERM, SIGHUP) never raise into the loop while the stand is armed; they only ask
for the stop, which the loop answers at its next cycle (10 ms) through :func:`safe_stop`, and
a second Ctrl-C is told to wait instead of skipping it. Before the stand is armed (links being
opened, nothing moving) and after it is safe, a signal ends the program at once.

Exit codes (``hil run``, ``hil demo``, ``hil replay``, ``hil fly``):

====  ==============================================================================
0     the profile completed, or the run reached its planned end (a run to failure)
1     the safety supervisor tripped (current, temperature, travel, link, stall, lateness,
      the controller's own abort)
2     invalid input: a scenario, stand configuration, recording or argument; nothing sent
3     an operator stop: SIGINT (Ctrl-C), SIGTERM or SIGHUP
4     the bridge itself failed (a driver, the recorder, its writer, the reasoning, low disk);
      the stand was stopped
5     the stand could not be confirmed stopped (the controller did not answer): its
      watchdog program and off-on-error are what hold it
====  ==============================================================================
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass

from drivers.galil import Galil, GalilError

EXIT_COMPLETE = 0
EXIT_TRIP = 1
EXIT_INVALID = 2
EXIT_OPERATOR = 3
EXIT_FAULT = 4
EXIT_UNSAFE = 5

SIGNALS = tuple(s for s in (signal.SIGINT, signal.SIGTERM, getattr(signal, "SIGHUP", None))
                if s is not None)
#: How long the safe stop keeps trying to reach a controller whose link dropped.
RECONNECT_SECONDS = 3.0


class StopRequested(BaseException):
    """A signal ended the program while nothing was armed.

    A BaseException, as Ctrl-C is: no ``except Exception`` on the way out may swallow it.
    """

    def __init__(self, name: str) -> None:
        super().__init__(f"stopped by {name}")
        self.name = name


class StopGuard:
    """Turns SIGINT/SIGTERM/SIGHUP into a stop request while the stand is armed.

    Installed only in the main thread (Python delivers signals there); elsewhere it is inert
    and :attr:`requested` stays None, so a campaign worker's run is stopped by its own ends.
    """

    def __init__(self, say: Callable[[str], None] | None = None) -> None:
        self.requested: str | None = None
        self._depth = 0  # nested arming()s
        self._say = say or (lambda text: print(text, file=sys.stderr, flush=True))
        self._previous: dict[int, object] = {}

    def _handle(self, signum: int, frame: object) -> None:
        name = signal.Signals(signum).name
        if not self.armed:
            raise StopRequested(name)
        if self.requested is None:
            self.requested = name
            self._say(f"{name}: stopping the stand safely (load off, AB, MO)…")
        else:
            self._say(f"{name}: the stand is being stopped and its recording closed; "
                      "this cannot be skipped, please wait")

    def request(self, name: str) -> None:
        """A stop asked for from elsewhere than a signal (the live view's stop button).

        The loop answers it as it answers Ctrl-C, with the safe stop. Ignored while nothing is armed
        (before the run, or after its recording closed, the stand is already safe).
        """
        if self.armed and self.requested is None:
            self.requested = name
            self._say(f"{name}: stopping the stand safely (load off, AB, MO)…")

    def __enter__(self) -> StopGuard:
        if threading.current_thread() is threading.main_thread():
            for s in SIGNALS:
                self._previous[s] = signal.signal(s, self._handle)
        return self

    def __exit__(self, *exc: object) -> None:
        for s, handler in self._previous.items():
            signal.signal(s, handler)  # type: ignore[arg-type]
        self._previous.clear()

    @property
    def armed(self) -> bool:
        """Whether a run is armed (a stop must go through the safe stop)."""
        return self._depth > 0

    @contextlib.contextmanager
    def arming(self) -> Iterator[None]:
        """While inside (nested or not), signals only ask for the stop.

        The caller answers it; the bridge stays armed from the run's start to its recording's close.
        """
        self._depth += 1
        try:
            yield
        finally:
            self._depth -= 1


@dataclass(frozen=True)
class StopOutcome:
    """What the safe stop achieved: ``confirmed`` when the controller read back motors off."""

    confirmed: bool
    detail: str


def safe_stop(galil: Galil, load_axis: str, axes: str, reconnect: bool = False) -> StopOutcome:
    """Load axis torque to zero, AB, MO — in that order — and read the motors back off.

    ``AB`` (not ``AB1``) also ends the controller's watchdog thread, which has nothing left
    to guard. Where the link dropped (``reconnect``, or a command fails) it reconnects and
    tries again for :data:`RECONNECT_SECONDS`: a controller that lost its host keeps the
    last torque until someone tells it otherwise, so getting back in is worth the wait.
    """
    deadline = time.monotonic() + RECONNECT_SECONDS
    last = ""
    first = True
    while True:
        try:
            if reconnect or not galil.connected or not first:
                galil.reconnect()
            first = False
            galil.command(f"OF{load_axis}=0")
            galil.command("AB")
            galil.command("MO")
            states = galil.command("MG " + ",".join(f"_MO{a}" for a in axes)).split()
            if all(float(s) == 1.0 for s in states):
                return StopOutcome(True, "load off, AB, MO sent; motors read back off")
            last = f"motors still on after MO ({' '.join(states)})"
        except (GalilError, OSError, ValueError) as exc:
            last = str(exc)
        first = False
        if time.monotonic() >= deadline:
            return StopOutcome(False, f"the controller could not be stopped from here: {last}")
        time.sleep(0.1)
