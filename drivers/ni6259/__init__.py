"""Driver for the NI PCI-6259 cards, in the shape of nidaqmx, over CAN or NI-DAQmx."""

from __future__ import annotations

from . import scale
from .constants import (
    READ_ALL_AVAILABLE,
    WAIT_INFINITELY,
    AcquisitionType,
    CJCSource,
    DAQmxErrors,
    TerminalConfiguration,
    ThermocoupleType,
    VoltageUnits,
)
from .errors import DaqError, DaqGapWarning, DaqNotFoundError, DaqReadError, DaqWarning
from .protocol import DaqTask
from .scale import Scale
from .system import DEFAULT_DEVICES, CanDevices, open_bus
from .task import Task


class DaqSystem:
    """The DAQ as a whole: pick a backend by name, then make tasks.

    ``DaqSystem.open("can", bus="virtual")`` reaches card emulators in this process,
    ``bus="remote", url="ws://127.0.0.1:PORT/"`` emulators in another process, and
    ``DaqSystem.open("nidaqmx")`` a real card through NI's driver.
    """

    def __init__(self, backend: str, devices: CanDevices | None = None,
                 grpc: str | None = None) -> None:
        self.backend = backend
        self.devices = devices
        #: ``HOST:PORT`` of NI's gRPC Device Server for the nidaqmx backend (None: local)
        self.grpc = grpc

    @classmethod
    def open(cls, backend: str = "can", bus: str = "virtual", channel: str = "flea",
             url: str | None = None, devices: dict[str, int] | None = None,
             grpc: str | None = None) -> DaqSystem:
        """``grpc="HOST:PORT"``: cards behind NI's gRPC Device Server.

        With the nidaqmx backend, no NI driver is needed on this machine (``nidaqmx[grpc]``).
        """
        if backend == "can":
            return cls("can", CanDevices(open_bus(bus, channel, url), devices))
        if backend == "nidaqmx":
            from .nidaqmx_backend import _nidaqmx

            _nidaqmx(grpc=grpc is not None)  # fail now, with the install hint
            return cls("nidaqmx", grpc=grpc)
        raise ValueError(f"unknown DAQ backend {backend!r}: use 'can' or 'nidaqmx'")

    def task(self, name: str = "") -> DaqTask:
        """A new task on this system's backend."""
        if self.backend == "nidaqmx":
            from .nidaqmx_backend import NidaqmxTask

            return NidaqmxTask(name, grpc=self.grpc)
        return Task(name, devices=self.devices)

    def close(self) -> None:
        """Close the CAN bus (nothing to close for the nidaqmx backend)."""
        if self.devices is not None:
            self.devices.close()

    def __enter__(self) -> DaqSystem:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


__all__ = [
    "DEFAULT_DEVICES",
    "READ_ALL_AVAILABLE",
    "WAIT_INFINITELY",
    "AcquisitionType",
    "CJCSource",
    "DAQmxErrors",
    "DaqError",
    "DaqGapWarning",
    "DaqNotFoundError",
    "DaqReadError",
    "DaqSystem",
    "DaqTask",
    "DaqWarning",
    "Scale",
    "Task",
    "TerminalConfiguration",
    "ThermocoupleType",
    "VoltageUnits",
    "scale",
]
