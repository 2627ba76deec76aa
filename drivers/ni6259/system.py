"""Where the DAQ cards are: a CAN bus chosen by a spec string, or NI-DAQmx for a real card.

* ``virtual`` — python-can's in-process bus (CI: the card emulators live in this process);
* ``remote`` — python-can-remote over a loopback WebSocket (``ws://127.0.0.1:PORT/``), for
  card emulators in another process (``hil emulate daq``);
* ``socketcan`` — a lab CAN FD interface (``can0``).

One bus per system, read by one pump that routes frames to the device they belong to, so the
high-speed card's traffic is copied once, not once per task.
"""

from __future__ import annotations

import threading
from collections import deque

import can

from . import frames

#: The FLEA stand's cards and their CAN base identifiers.
DEFAULT_DEVICES = {"Dev1": 0x100, "Dev2": 0x200}


def open_bus(spec: str = "virtual", channel: str = "flea", url: str | None = None) -> can.BusABC:
    """Open the bus a spec names (no other configuration is read from files or env)."""
    if spec == "virtual":
        return can.Bus(interface="virtual", channel=channel, ignore_config=True)
    if spec == "remote":
        if not url:
            raise ValueError("the remote bus needs url='ws://127.0.0.1:PORT/'")
        return can.Bus(url, interface="remote", ignore_config=True)
    if spec == "socketcan":
        return can.Bus(interface="socketcan", channel=channel, fd=True, ignore_config=True)
    raise ValueError(f"unknown bus {spec!r}: use virtual, remote or socketcan")


class CanDevices:
    """The bus and, per device, queues of status and data frames waiting to be read."""

    def __init__(self, bus: can.BusABC, devices: dict[str, int] | None = None) -> None:
        self.bus = bus
        self.devices = dict(devices or DEFAULT_DEVICES)
        self._by_id: dict[int, tuple[str, int]] = {}
        for name, base in self.devices.items():
            self._by_id[base + frames.STATUS] = (name, frames.STATUS)
            self._by_id[base + frames.DATA] = (name, frames.DATA)
        self.status: dict[str, deque[bytes]] = {n: deque() for n in self.devices}
        self.data: dict[str, deque[bytes]] = {n: deque() for n in self.devices}
        self.lock = threading.Lock()
        self.foreign = 0  # frames for no known device
        self._closed = False

    def pump(self, timeout: float = 0.0) -> int:
        """Move every frame waiting on the bus to its device queue; returns how many."""
        n = 0
        with self.lock:
            msg = self.bus.recv(timeout)
            while msg is not None:
                n += 1
                route = self._by_id.get(msg.arbitration_id)
                if route is None:
                    self.foreign += 1
                else:
                    (self.status if route[1] == frames.STATUS else self.data)[route[0]].append(
                        bytes(msg.data)
                    )
                msg = self.bus.recv(0.0)
        return n

    def send_config(self, device: str, payload: bytes) -> None:
        """Send a configuration frame to ``device``."""
        msg = can.Message(arbitration_id=self.devices[device] + frames.CONFIG,
                          is_extended_id=False, is_fd=True, bitrate_switch=True, data=payload)
        self.bus.send(msg, timeout=1.0)

    def close(self) -> None:
        """Shut the CAN bus down (once)."""
        if not self._closed:
            self._closed = True
            self.bus.shutdown()


_default: CanDevices | None = None
_default_lock = threading.Lock()


def default_devices() -> CanDevices:
    """The system a bare ``Task()`` uses, as nidaqmx uses the local DAQmx system.

    The in-process virtual bus on channel ``flea`` (where ``DaqSystem.open()`` and an emulated stand
    built in this process with ``channel="flea"`` put the cards), opened once.
    """
    global _default
    with _default_lock:
        if _default is None or _default._closed:
            _default = CanDevices(open_bus("virtual", "flea"))
        return _default

