"""The Galil DMC-40x0 client: one class for every link (TCP, RS-232, pty).

One command is in flight per connection (Galil application note 4413, and gclib's own rule),
guarded by a lock so threads may share a client. Every read runs against a monotonic deadline
and ends at the reply's own terminator (``:`` or ``?``), never at a bare read-until-colon: a
rejected command has no colon. A ``?`` is followed by ``TC1`` and raised as
:class:`GalilCommandError` carrying the controller's code and text.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from collections.abc import Iterable

from .errors import GalilCommandError, GalilConnectionError, GalilProtocolError, GalilTimeoutError
from .link import ByteLink, LinkSpec, resolve
from .protocol import OK, ReplyFramer, count_replies, parse_number, parse_values
from .record import HEADER, DataRecord, decode_record

log = logging.getLogger(__name__)

#: gclib's default command timeout.
DEFAULT_TIMEOUT = 5.0
#: Stop codes that mean "still moving" (independent, PVT, contour, ECAM, vector).
MOVING_STOP_CODES = frozenset({0, 30, 50, 60, 100})


class Galil:
    """A connection to a DMC-40x0 controller (or its emulator).

    Use :meth:`open` with a URL (see :mod:`drivers.galil.link`); the object is a context
    manager and :meth:`close` is safe to call twice.
    """

    def __init__(self, spec: LinkSpec, timeout: float = DEFAULT_TIMEOUT) -> None:
        self.spec = spec
        self.timeout = timeout
        self._lock = threading.RLock()
        self._link: ByteLink | None = None
        self._framer = ReplyFramer()
        self._messages: deque[str] = deque(maxlen=10000)
        self._closed = False
        self._connect()

    @classmethod
    def open(cls, url: str, timeout: float = DEFAULT_TIMEOUT) -> Galil:
        """Connect to ``url`` (``socket://host:23``, a bare address, a device or pty path)."""
        return cls(resolve(url), timeout)

    # -- lifecycle ---------------------------------------------------------------------

    def _connect(self) -> None:
        self._link = ByteLink(self.spec, connect_timeout=self.timeout)
        self._framer = ReplyFramer()
        if self.spec.is_serial:
            # Serial ports echo (EO1) until told otherwise; a CR first flushes a half line
            # a previous session may have left in the controller's buffer.
            self._link.write(b"\rEO0\r")
            deadline = time.monotonic() + min(self.timeout, 1.0)
            seen = bytearray()
            while time.monotonic() < deadline and not seen.endswith(b"EO0\r:"):
                seen += self._link.read_some(0.05)
            self._link.drain()

    def reconnect(self) -> None:
        """Drop the link and open it again (after a GalilConnectionError)."""
        with self._lock:
            if self._link is not None:
                self._link.close()
            self._link = None
            self._closed = False
            self._connect()

    def close(self) -> None:
        """Close the link; a later command raises GalilConnectionError."""
        with self._lock:
            if self._link is not None:
                self._link.close()
                self._link = None
            self._closed = True

    @property
    def connected(self) -> bool:
        """Whether a link is open."""
        return self._link is not None

    def __enter__(self) -> Galil:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- the conversation --------------------------------------------------------------

    def _require_link(self) -> ByteLink:
        if self._link is None:
            raise GalilConnectionError(
                f"{self.spec.url}: not connected" + (" (closed)" if self._closed else "")
            )
        return self._link

    def _exchange(self, line: str, timeout: float, payload: bytes | None = None,
                  wanted: int | None = None) -> list:
        """Send one line, return its replies (one per command on the line)."""
        if payload is None:
            if "\r" in line or "\n" in line:
                raise ValueError("one command line at a time (no CR/LF inside)")
            try:
                payload = line.encode("ascii") + b"\r"
            except UnicodeEncodeError:
                raise ValueError(f"non-ASCII in command {line!r}") from None
            wanted = count_replies(line)
        elif wanted is None:
            raise ValueError("a prepared payload comes with the number of replies it earns")
        link = self._require_link()
        framer = self._framer
        framer.replies.clear()
        try:
            link.write(payload)
            deadline = time.monotonic() + timeout
            while len(framer.replies) < wanted:
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    partial = framer.partial
                    # Start the next command clean: forget what this one half-said.
                    self._framer = ReplyFramer()
                    self._framer.messages = framer.messages
                    raise GalilTimeoutError(line, timeout, partial)
                framer.feed(link.read_some(remaining))
        except GalilConnectionError:
            self._link = None
            link.close()
            raise
        finally:
            if framer.messages:
                self._messages.extend(framer.messages)
                framer.messages.clear()
        replies = list(framer.replies)
        framer.replies.clear()
        return replies

    def command(self, text: str, timeout: float | None = None) -> str:
        """Send a command (or a ``;`` line) and return its data, stripped of the frame.

        Raises :class:`GalilCommandError` on ``?`` (after asking ``TC1`` for the reason),
        :class:`GalilTimeoutError` past the deadline, :class:`GalilConnectionError` if the
        link is lost.
        """
        timeout = self.timeout if timeout is None else timeout
        with self._lock:
            replies = self._exchange(text, timeout)
            for reply in replies:
                if not reply.ok:
                    code, message = self._why(timeout)
                    raise GalilCommandError(code, message, text)
            return "\r\n".join(r.text.strip() for r in replies if r.text)

    def replies(self, text: str, timeout: float | None = None) -> list:
        """Send a command line and return its :class:`~.protocol.Reply` objects.

        One per instruction, ``?`` included, without asking ``TC1`` (which would clear the code a
        caller such as a gclib-style script asks for itself).
        """
        timeout = self.timeout if timeout is None else timeout
        with self._lock:
            return self._exchange(text, timeout)

    def _why(self, timeout: float) -> tuple[int, str]:
        replies = self._exchange("TC1", timeout)
        text = replies[0].text.strip() if replies and replies[0].ok else ""
        code_text, _, message = text.partition(" ")
        try:
            return int(float(code_text)), message.strip()
        except ValueError:
            return -1, text or "controller gave no TC1 reason"

    def download(self, program: str, timeout: float | None = None) -> None:
        """``DL`` a program (lines separated by newlines); the controller answers ``::``."""
        lines = [line.rstrip("\r") for line in program.strip("\n").split("\n")]
        if any("\\" in line or not line.isascii() for line in lines):
            raise ValueError("program lines must be ASCII without a backslash")
        payload = b"DL\r" + b"".join(line.encode() + b"\r" for line in lines) + b"\\\r"
        timeout = self.timeout if timeout is None else timeout
        with self._lock:
            replies = self._exchange("DL", timeout, payload, wanted=2)
            if not all(r.ok for r in replies):
                code, message = self._why(timeout)
                raise GalilCommandError(code, message, "DL")

    def number(self, text: str) -> float:
        """A command whose reply is one number (``MG _TPA``, ``TPA``)."""
        return parse_number(self.command(text))

    def values(self, text: str) -> list[float]:
        """A command whose reply is comma-separated numbers (``TP``, ``KP ?,?,?``)."""
        return parse_values(self.command(text))

    # -- typed helpers -----------------------------------------------------------------

    def position(self, axis: str = "A") -> int:
        """Motor (encoder) position, counts (``TP``)."""
        return int(self.number(f"TP{_axis(axis)}"))

    def reference_position(self, axis: str = "A") -> int:
        """``RP``: the commanded (reference) position in counts."""
        return int(self.number(f"RP{_axis(axis)}"))

    def error(self, axis: str = "A") -> int:
        """Position error RP − TP, counts (``TE``)."""
        return int(self.number(f"TE{_axis(axis)}"))

    def velocity(self, axis: str = "A") -> float:
        """Filtered velocity, counts/s (``TV``)."""
        return self.number(f"TV{_axis(axis)}")

    def torque(self, axis: str = "A") -> float:
        """Motor command voltage, V (``TT``)."""
        return self.number(f"TT{_axis(axis)}")

    def stop_code(self, axis: str = "A") -> int:
        """``SC``: the axis's stop code."""
        return int(self.number(f"SC{_axis(axis)}"))

    def moving(self, axis: str = "A") -> bool:
        """Whether the axis is profiling a move (``_BG``)."""
        return self.number(f"MG _BG{_axis(axis)}") != 0

    def servo_here(self, axes: str = "") -> None:
        """``SH``: servo here on ``axes`` (all when empty)."""
        self.command(f"SH {_axes(axes)}".rstrip())

    def motor_off(self, axes: str = "") -> None:
        """``MO``: motor off on ``axes`` (all when empty)."""
        self.command(f"MO {_axes(axes)}".rstrip())

    def move_absolute(self, axis: str, counts: int, speed: float | None = None,
                      begin: bool = True) -> None:
        """``PA`` to ``counts``, at ``speed`` when given, and ``BG`` unless ``begin`` is False."""
        a = _axis(axis)
        line = f"PA{a}={int(counts)}"
        if speed is not None:
            line = f"SP{a}={int(speed)};" + line
        self.command(line + (f";BG{a}" if begin else ""))

    def move_relative(self, axis: str, counts: int, speed: float | None = None,
                      begin: bool = True) -> None:
        """``PR`` by ``counts``, at ``speed`` when given, and ``BG`` unless ``begin`` is False."""
        a = _axis(axis)
        line = f"PR{a}={int(counts)}"
        if speed is not None:
            line = f"SP{a}={int(speed)};" + line
        self.command(line + (f";BG{a}" if begin else ""))

    def jog(self, axis: str, speed: float, begin: bool = True) -> None:
        """``JG`` at ``speed`` counts/s, and ``BG`` unless ``begin`` is False."""
        a = _axis(axis)
        self.command(f"JG{a}={int(speed)}" + (f";BG{a}" if begin else ""))

    def begin(self, axes: str = "") -> None:
        """``BG`` on ``axes`` (all when empty)."""
        self.command(f"BG {_axes(axes)}".rstrip())

    def stop(self, axes: str = "") -> None:
        """``ST`` on ``axes`` (all when empty): a decelerated stop."""
        self.command(f"ST {_axes(axes)}".rstrip())

    def abort(self, motion_only: bool = False) -> None:
        """``AB``: abort motion and programs (``AB1``: motion only)."""
        self.command("AB1" if motion_only else "AB")

    def set_output(self, bit: int, on: bool) -> None:
        """``SB``/``CB``: set or clear digital output ``bit``."""
        self.command(f"{'SB' if on else 'CB'} {int(bit)}")

    def outputs(self) -> int:
        """Digital outputs 1–8 as a bit field (``MG _OP0``)."""
        return int(self.number("MG _OP0"))

    def inputs(self) -> int:
        """Digital inputs 1–8 as a bit field (``TI0``)."""
        return int(self.number("TI 0"))

    def analog_in(self, channel: int) -> float:
        """Analog input ``channel`` (1–8), volts (``MG @AN[n]``)."""
        return self.number(f"MG @AN[{int(channel)}]")

    def wait_motion_complete(self, axes: str = "A", timeout: float = 60.0,
                             poll: float = 0.01, sleep=time.sleep) -> None:
        """Poll ``MG _BGm`` until every axis has finished its profile (gclib's way).

        ``sleep`` lets a lockstep run advance its clock between polls instead of sleeping.
        """
        deadline = time.monotonic() + timeout
        for a in _axes(axes) or "ABC":
            while self.number(f"MG _BG{a}") != 0:
                if time.monotonic() > deadline:
                    raise GalilTimeoutError(f"motion complete {axes}", timeout, b"")
                sleep(poll)

    def revision(self) -> str:
        """Firmware revision string (the ``^R^V`` control command)."""
        return self.command("\x12\x16")

    # -- data records and unsolicited messages -----------------------------------------

    def data_record(self, timeout: float | None = None) -> DataRecord:
        """One data record by ``QR`` on the command link (binary reply, then ``:``)."""
        timeout = self.timeout if timeout is None else timeout
        with self._lock:
            link = self._require_link()
            leftover = self._framer.partial
            if leftover:
                raise GalilProtocolError(f"unread bytes before QR: {leftover!r}")
            buf = bytearray()
            deadline = time.monotonic() + timeout
            link.write(b"QR\r")
            try:
                while True:
                    if len(buf) >= 1 and buf[0] == 0x3F:  # '?'
                        code, message = self._why(timeout)
                        raise GalilCommandError(code, message, "QR")
                    if len(buf) >= HEADER.size:
                        size = HEADER.unpack_from(buf)[2]
                        if len(buf) >= size + 1:
                            if buf[size : size + 1] != OK:
                                tail = bytes(buf[size : size + 1])
                                raise GalilProtocolError(f"QR record ends {tail!r}, not ':'")
                            if len(buf) > size + 1:
                                self._framer.feed(bytes(buf[size + 1 :]))
                            return decode_record(bytes(buf[:size]))
                    remaining = deadline - time.monotonic()
                    if remaining <= 0:
                        raise GalilTimeoutError("QR", timeout, bytes(buf))
                    buf += link.read_some(remaining)
            except GalilConnectionError:
                self._link = None
                link.close()
                raise

    def data_record_stream(self, samples: int = 2, udp_port: int | None = None,
                           background: bool = True):
        """Start ``DR`` streaming to a new UDP handle (same host; UDP port = the TCP port).

        A real controller accepts UDP on port 23 and on any port ≥ 1000 (IK); the emulator
        listens for UDP on its TCP port number. ``background`` keeps the socket drained on a
        thread of its own (see :class:`DataRecordStream`).
        """
        from .datarecord_stream import DataRecordStream

        if self.spec.host is None:
            raise GalilConnectionError("data records need an Ethernet link (not serial)")
        tm = self.number("MG _TM")
        return DataRecordStream(self.spec.host, udp_port or self.spec.port or 23, samples,
                                sample_period=tm / 1.024e6, timeout=self.timeout,
                                background=background)

    def messages(self, timeout: float = 0.0) -> list[str]:
        """Unsolicited lines (high-bit bytes under ``CW1``) received so far on this link.

        With a ``timeout``, waits up to that long for at least one complete line.
        """
        deadline = time.monotonic() + timeout
        with self._lock:
            while self._link is not None:
                remaining = deadline - time.monotonic()
                self._framer.feed(self._link.read_some(max(remaining, 0.0) if not
                                  (self._messages or self._framer.messages) else 0.0))
                self._messages.extend(self._framer.messages)
                self._framer.messages.clear()
                if self._messages or remaining <= 0:
                    break
            out = list(self._messages)
            self._messages.clear()
            return out


def _axis(axis: str) -> str:
    a = axis.strip().upper()
    if len(a) != 1 or a not in "ABCDEFGH":
        raise ValueError(f"not an axis: {axis!r}")
    return a


def _axes(axes: str | Iterable[str]) -> str:
    return "".join(_axis(a) for a in axes)
