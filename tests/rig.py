"""A lockstep FLEA stand for tests: the plant behind the Galil emulator, the two DAQ cards on
a virtual CAN bus, and the drivers on the other side of both links."""

from __future__ import annotations

import math

from drivers.clock import LockstepClock
from drivers.ni6259 import DaqSystem
from emulators.galil import LocalLink
from emulators.stand import EmulatedStand


class Rig:
    def __init__(self, faults: list[dict] | None = None, seed: int = 0,
                 open_loop=None, environment: str | None = None) -> None:
        """``open_loop(t) -> [volts A, B, C]`` steps the stand without the Galil servo;
        ``environment``: the stand's surroundings (None: clean)."""
        # the controller in-process (no server): the tests talk to it through LocalLink
        self.emulated = EmulatedStand(seed, faults or [], galil=None, environment=environment)
        self.stand, self.galil, self.rack = (self.emulated.plant, self.emulated.controller,
                                             self.emulated.rack)
        self.link = LocalLink(self.galil)
        self.channel = self.emulated.channel
        self.clock = LockstepClock()
        if open_loop is None:
            self.emulated.attach(self.clock)
        else:
            from emulators.plant.stepper import StandStepper

            self.clock.attach(StandStepper(self.stand, open_loop))
            self.clock.attach(self.rack)
        self.daq = DaqSystem.open("can", bus="virtual", channel=self.channel)

    def command(self, line: str) -> bytes:
        reply = self.link.command(line)
        assert not reply.endswith(b"?"), (line, reply)
        return reply

    def servo(self) -> None:
        self.command("KPA=12;KDA=80;KIA=0.5;KPB=12;KDB=80;KIB=0.5")
        self.command("ACA=4000000;DCA=4000000;SPA=400000;ACB=4000000;DCB=4000000;SPB=400000")
        self.command("KPC=0;KDC=0;KIC=0;SH;PTA=1;PTB=1")

    def sine(self, axis: str, t: float, amplitude_m: float = 0.04, hz: float = 0.25) -> None:
        p = self.stand.params.faulty
        counts = amplitude_m * p.counts_per_rev / p.lead
        self.command(f"PA{axis}={round(counts * math.sin(2 * math.pi * hz * t))}")

    def close(self) -> None:
        self.daq.close()
        self.emulated.close()
