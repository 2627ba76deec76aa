"""A lockstep FLEA stand for tests: the plant behind the Galil emulator, the two DAQ cards on
a virtual CAN bus, and the drivers on the other side of both links."""

from __future__ import annotations

import itertools
import math

from drivers.clock import LockstepClock
from drivers.ni6259 import DaqSystem
from drivers.ni6259.system import open_bus
from emulators.galil import DMC4030, LocalLink
from emulators.ni6259 import flea_rack
from emulators.plant import FaultSchedule, Stand, load_parameters

_channels = itertools.count()


class Rig:
    def __init__(self, faults: list[dict] | None = None, seed: int = 0,
                 open_loop=None) -> None:
        """``open_loop(t) -> [volts A, B, C]`` steps the stand without the Galil servo."""
        self.stand = Stand(load_parameters(seed=seed), FaultSchedule.from_table(faults or []),
                           seed=seed)
        self.galil = DMC4030(plant=self.stand)
        self.link = LocalLink(self.galil)
        self.channel = f"rig-{next(_channels)}"
        self.card_bus = open_bus("virtual", self.channel)
        self.rack = flea_rack(self.stand, self.card_bus, seed=seed)
        self.clock = LockstepClock()
        if open_loop is None:
            self.clock.attach(self.galil)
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
        self.rack.shutdown()
        self.card_bus.shutdown()
