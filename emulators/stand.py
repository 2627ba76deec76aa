"""The emulated FLEA stand, built in one place.

The physics, the DMC-4030 driving it, both NI-6259 cards on a CAN bus, and the servers other
processes reach them through.

Every user of an emulated stand — the bridge's assembly, ``hil emulate stand`` and ``hil
emulate daq``, the tests' rig — builds it here, so the wiring (which card samples which
sensor, which controller drives which plant, what closes in which order) exists once.
A lockstep clock steps it (:meth:`EmulatedStand.attach`); on the real-time clock it runs its
own threads (:meth:`EmulatedStand.start_realtime`); :meth:`EmulatedStand.close` stops it.
"""

from __future__ import annotations

import contextlib
import itertools
import os
from collections.abc import Callable

from drivers.clock import Clock
from drivers.ni6259.system import open_bus

from .galil import DMC4030, GalilServer
from .ni6259 import CardRack, flea_rack
from .plant import FaultSchedule, Stand, load_parameters

_channels = itertools.count()


def _address(text: str) -> tuple[str, int]:
    host, _, port = text.rpartition(":")
    return host or "127.0.0.1", int(port or 0)


class EmulatedStand:
    """The stand and its emulated hardware, with the links the drivers use.

    ``galil`` is ``HOST:PORT`` for the controller's TCP/UDP server (None: no server, for a
    caller that talks to :attr:`controller` in-process); ``bus`` is the cards' CAN bus
    (``virtual`` or ``socketcan``) on ``channel`` (a fresh virtual channel by default);
    ``remote`` is ``HOST:PORT`` for a websocket server that gives other processes the
    virtual bus (with ``token``, only at ``/TOKEN``). ``cards=False`` leaves the DAQ out
    (the calibration steps the controller alone); ``plant`` brings a stand built elsewhere.
    ``environment`` is the stand's surroundings (``clean``, ``realistic`` or a TOML file:
    :func:`emulators.plant.parameters.load_environment`).
    """

    def __init__(self, seed: int = 0, faults: FaultSchedule | list[dict] | None = None, *,
                 galil: str | None = "127.0.0.1:0", idle_timeout: float = 60.0,
                 bus: str = "virtual", channel: str | None = None,
                 remote: str | None = None, token: str = "",
                 plant: Stand | None = None, cards: bool = True,
                 environment: str | None = None) -> None:
        if isinstance(faults, list):
            faults = FaultSchedule.from_table(faults)
        self.plant = plant or Stand(load_parameters(seed=seed, environment=environment), faults,
                                    seed=seed)
        self.controller = DMC4030(plant=self.plant)
        self._closers: list[Callable[[], None]] = []
        self.galil_server: GalilServer | None = None
        self.bus_server = None
        try:
            if galil is not None:
                host, port = _address(galil)
                self.galil_server = GalilServer(self.controller, host=host, port=port,
                                                idle_timeout=idle_timeout)
                self._closers.append(self.galil_server.close)
            self.channel = channel or f"hil-stand-{os.getpid()}-{next(_channels)}"
            if remote is not None:
                from .ni6259.remote import RemoteBusServer

                host, port = _address(remote)
                self.bus_server = RemoteBusServer(self.channel, host, port, token)
                self._closers.append(self.bus_server.close)
            self.card_bus = self.rack = None
            if cards:
                self.card_bus = open_bus(bus, self.channel)
                self._closers.append(self.card_bus.shutdown)
                self.rack: CardRack | None = flea_rack(self.plant, self.card_bus, seed=seed)
                self._closers.append(self.rack.shutdown)
        except BaseException:
            self.close()
            raise

    @property
    def galil_url(self) -> str:
        """The URL the stand's DMC-4030 is served at."""
        if self.galil_server is None:
            raise RuntimeError("this stand serves no Galil link (built with galil=None)")
        return self.galil_server.url

    @property
    def bus_url(self) -> str:
        """The URL the stand's CAN bus is served at (websocket)."""
        if self.bus_server is None:
            raise RuntimeError("this stand serves no remote bus (built with remote=None)")
        return self.bus_server.url

    def attach(self, clock: Clock) -> None:
        """Let a lockstep clock step the controller (and the plant behind it) and the cards."""
        clock.attach(self.controller)
        if self.rack is not None:
            clock.attach(self.rack)

    def start_realtime(self, clock: Clock) -> None:
        """Run the servo and the cards on their own threads against ``clock``."""
        self.controller.start_realtime(clock)
        self._closers.append(self.controller.stop_realtime)
        if self.rack is not None:
            self.rack.start_realtime()

    def close(self) -> None:
        """Stop the cards and the servo first, then the links (the reverse of building)."""
        for close in reversed(self._closers):
            with contextlib.suppress(Exception):  # every part closes, whatever one says
                close()
        self._closers.clear()
