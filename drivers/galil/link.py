"""Byte links to a controller, chosen by URL through pyserial's ``serial_for_url``.

Accepted forms (the same client code runs on each):

* ``socket://192.168.0.2:23`` — the controller's Ethernet command port (TCP);
* ``192.168.0.2`` or ``192.168.0.2:1000`` or gclib's ``"192.168.0.2 --direct -s ALL"`` —
  a bare address as gclib takes it (TCP, port 23 unless given);
* ``/dev/ttyUSB0``, ``COM3`` — RS-232 at 115200 8N1 with RTS/CTS, as the DMC-40x0 main port;
* ``/dev/pts/N`` — a pty (an emulator's virtual serial port; no hardware handshake);
* any other pyserial URL (``loop://``, ``rfc2217://…``).
"""

from __future__ import annotations

import contextlib
import os
import re
import select
import socket
import time
from dataclasses import dataclass

import serial

from . import turnaround
from .errors import GalilConnectionError

_BARE_ADDRESS = re.compile(r"^(?P<host>[A-Za-z0-9.\-]+|\[[0-9a-fA-F:]+\])(?::(?P<port>\d+))?$")


@dataclass(frozen=True)
class LinkSpec:
    """What a URL resolved to: pyserial URL plus serial settings, and the TCP endpoint."""

    url: str
    is_serial: bool
    host: str | None = None
    port: int | None = None
    rtscts: bool = False


def resolve(url: str) -> LinkSpec:
    """Turn a user's address into a pyserial URL (never any I/O)."""
    text = url.strip().split()[0] if url.strip() else ""
    if not text:
        raise ValueError("empty controller address")
    if text.startswith("socket://"):
        m = _BARE_ADDRESS.match(text[len("socket://"):].split("?")[0])
        if not m:
            raise ValueError(f"bad socket URL {url!r}")
        return LinkSpec(text, False, m["host"], int(m["port"] or 23))
    if "://" in text:
        return LinkSpec(text, True)
    if text.startswith("/") or re.match(r"^COM\d+$", text, re.IGNORECASE):
        return LinkSpec(text, True, rtscts=not text.startswith(("/dev/pts/", "/dev/ptmx")))
    m = _BARE_ADDRESS.match(text)
    if not m:
        raise ValueError(f"not a controller address: {url!r}")
    host, port = m["host"], int(m["port"] or 23)
    return LinkSpec(f"socket://{host}:{port}", False, host, port)


class ByteLink:
    """A pyserial port used as a non-blocking byte pipe with ``select``-based waits.

    pyserial's ``read(n)`` waits for ``n`` bytes or its timeout; a Galil reply has no length,
    so the port runs with timeout 0 (read what is there) and this class waits on the file
    descriptor against the caller's monotonic deadline.
    """

    def __init__(self, spec: LinkSpec, connect_timeout: float = 5.0) -> None:
        self.spec = spec
        self.write_timeout = connect_timeout
        try:
            self.port = serial.serial_for_url(
                spec.url, do_not_open=True, timeout=0, write_timeout=connect_timeout
            )
            if spec.is_serial:
                self.port.baudrate = 115200
                self.port.bytesize = serial.EIGHTBITS
                self.port.parity = serial.PARITY_NONE
                self.port.stopbits = serial.STOPBITS_ONE
                self.port.rtscts = spec.rtscts
            self.port.open()
        except (serial.SerialException, OSError, ValueError) as exc:
            raise GalilConnectionError(f"cannot open {spec.url}: {exc}") from exc
        try:
            self._fd: int | None = self.port.fileno()
        except Exception:  # loop:// has no descriptor; fall back to polling reads
            self._fd = None
        # The driver itself never polls for a reply (drivers/galil/turnaround.py says why), but
        # it names its TCP endpoint, so that an emulator in this process that polls for its
        # clients knows this one shares its interpreter lock.
        self._endpoint = None
        sock = getattr(self.port, "_socket", None)
        if sock is not None:
            with contextlib.suppress(OSError):
                self._endpoint = sock.getsockname()[:2]
                turnaround.here(self._endpoint)

    def write(self, data: bytes) -> None:
        """Write everything or raise; a descriptor-backed port is written directly.

        pyserial's own ``write`` polls ``select`` and its timeout object on every call, which
        on a 10 µs command budget is most of the cost; the port stays pyserial's to open,
        configure and close.
        """
        try:
            if self._fd is None:
                self.port.write(data)
                return
            view = memoryview(data)
            deadline = None
            while view:
                try:
                    view = view[os.write(self._fd, view):]
                except BlockingIOError:
                    if deadline is None:
                        deadline = time.monotonic() + self.write_timeout
                    remaining = deadline - time.monotonic()
                    if remaining <= 0:
                        raise GalilConnectionError(
                            f"write to {self.spec.url} timed out (peer not reading)"
                        ) from None
                    select.select([], [self._fd], [], remaining)
        except (serial.SerialException, OSError) as exc:
            raise GalilConnectionError(f"write to {self.spec.url} failed: {exc}") from exc

    def read_some(self, timeout: float) -> bytes:
        """Whatever arrives within ``timeout`` seconds (b"" if nothing did)."""
        try:
            if self._fd is not None:
                ready, _, _ = select.select([self._fd], [], [], max(timeout, 0.0))
                if not ready:
                    return b""
                # The descriptor is the socket or tty itself and pyserial keeps no buffer of
                # its own, so one os.read replaces pyserial's second select per chunk.
                data = os.read(self._fd, 65536)
                if not data:
                    raise GalilConnectionError(f"{self.spec.url}: link closed by the peer")
                return data
            self.port.timeout = max(timeout, 0.0)
            data = self.port.read(max(self.port.in_waiting, 1))
            self.port.timeout = 0
            return data
        except (serial.SerialException, OSError) as exc:
            raise GalilConnectionError(f"read from {self.spec.url} failed: {exc}") from exc

    def drain(self) -> bytes:
        """Discard and return what is already waiting (a stale reply after a timeout)."""
        out = bytearray()
        while True:
            chunk = self.read_some(0.0)
            if not chunk:
                return bytes(out)
            out += chunk

    def close(self) -> None:
        """Close the port; closing a dead link must not raise.

        A ``socket://`` port is shut down here rather than by pyserial, whose socket handler
        then sleeps 0.3 s "for quick reconnects" to servers that take one client at a time.
        The controller gives every connection its own handle, and the sleep was most of a
        campaign scenario's tear-down (and a third of a second of every test's).
        """
        if self._endpoint is not None:
            turnaround.gone(self._endpoint)
        sock = getattr(self.port, "_socket", None)
        if sock is not None and self.spec.url.startswith("socket://"):
            with contextlib.suppress(OSError):
                sock.shutdown(socket.SHUT_RDWR)
            with contextlib.suppress(OSError):
                sock.close()
            self.port._socket = None
            self.port.is_open = False
            return
        with contextlib.suppress(Exception):
            self.port.close()
