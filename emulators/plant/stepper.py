"""Step the stand on its own, without a motion controller: amplifier commands from a function.

For measuring the plant and the DAQ apart from the Galil servo (the DAQ benchmark), and for
physics checks that need no closed loop. A lockstep clock attaches it like any device.
"""

from __future__ import annotations

from collections.abc import Callable

from .stand import Stand


class StandStepper:
    """Advance ``stand`` at ``rate`` Hz, asking ``command(t)`` for the three amplifier volts."""

    def __init__(self, stand: Stand, command: Callable[[float], list[float]],
                 rate: float = 1024.0) -> None:
        self.stand = stand
        self.command = command
        self.dt = 1.0 / rate

    def advance_to(self, t: float) -> None:
        """Step the stand at its own rate up to stand time ``t``."""
        stand, dt, command = self.stand, self.dt, self.command
        while stand.t + dt <= t + 1e-12:
            stand.step(command(stand.t), dt)
