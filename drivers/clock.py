"""Clocks: the only source of time for the bridge and the emulators.

The bridge never sleeps on its own; it asks a :class:`Clock`. Two kinds exist:

* :class:`RealTimeClock` is wall time (optionally paced faster by a speed factor). Emulators
  run their own threads and read ``now()``; this is what a real stand uses.
* :class:`LockstepClock` owns the emulated world: ``sleep_until(t)`` advances every attached
  device (plant, Galil servo loop, DAQ sample clocks) to ``t``, which delivers everything they
  emit for that interval onto their links before returning. Runs are then deterministic and as
  fast as the CPU allows while every command and sample still crosses the real link code.

The clocks live in ``drivers`` (the bottom layer) so that emulators and the bridge can share
them without breaking the one-way import rule.
"""

from __future__ import annotations

import threading
import time
from abc import ABC, abstractmethod
from typing import Protocol


class Steppable(Protocol):
    """A device whose time a lockstep clock drives."""

    def advance_to(self, t: float) -> None:
        """Run the device's own dynamics up to time ``t`` (seconds) and emit what it emits."""


class Clock(ABC):
    """Time as the stand sees it, in seconds from the start of the run."""

    #: True when devices must run their own threads (real-time), False in lockstep.
    realtime: bool = True

    @abstractmethod
    def now(self) -> float:
        """Current stand time, seconds."""

    @abstractmethod
    def sleep_until(self, t: float) -> None:
        """Return once stand time has reached ``t``."""

    def attach(self, device: Steppable) -> None:  # noqa: B027 - optional hook
        """Register a device; only a lockstep clock steps it."""


class RealTimeClock(Clock):
    """Wall time from ``time.monotonic``, scaled by ``speed`` (1 = real time)."""

    realtime = True

    def __init__(self, speed: float = 1.0) -> None:
        if speed <= 0:
            raise ValueError("speed must be positive")
        self.speed = speed
        self._origin = time.monotonic()

    def now(self) -> float:
        """Seconds of stand time since the clock started."""
        return (time.monotonic() - self._origin) * self.speed

    def sleep_until(self, t: float) -> None:
        """Block until stand time ``t``."""
        # Sleep most of the way, then spin briefly: time.sleep alone overshoots by up to the
        # scheduler's slice, which is the jitter a 1 kHz control loop cannot afford.
        while True:
            remaining = (t - self.now()) / self.speed
            if remaining <= 0:
                return
            if remaining > 0.0015:
                time.sleep(remaining - 0.001)
            else:
                time.sleep(0)


class LockstepClock(Clock):
    """Simulated time that moves only when asked, stepping every attached device."""

    realtime = False

    def __init__(self) -> None:
        self._t = 0.0
        self._devices: list[Steppable] = []
        self._lock = threading.Lock()

    def attach(self, device: Steppable) -> None:
        """Step ``device`` with this clock from now on."""
        with self._lock:
            self._devices.append(device)

    def now(self) -> float:
        """The stand time the clock has reached."""
        return self._t

    def sleep_until(self, t: float) -> None:
        """Advance every attached device to ``t``, then the clock (never backwards)."""
        with self._lock:
            if t < self._t:
                return
            for device in self._devices:
                device.advance_to(t)
            self._t = t

    def advance(self, dt: float) -> None:
        """Convenience for tests: move time forward by ``dt`` seconds."""
        self.sleep_until(self._t + dt)
