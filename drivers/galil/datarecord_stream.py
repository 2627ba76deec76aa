"""``DR`` streaming: data records over UDP, decoded into SampleBlocks.

The host opens a UDP socket to the controller, asks ``WH`` over it to learn which Ethernet
handle that socket holds, and sends ``DR n,handle`` on it: from then on the controller sends
one record per datagram every ``n`` servo samples. Sample numbers (a 16-bit servo-tick
counter) are unwrapped into a time base, and a gap between consecutive records is counted
as lost records, never hidden.
"""

from __future__ import annotations

import contextlib
import select
import socket
import threading
import time
from collections import deque
from functools import lru_cache

import numpy as np
from numba import njit

from .. import dtypes
from ..dtypes import field_names, field_offset
from ..numba_cache import depends_on
from ..streams import SampleBlock, Stream
from . import record as record_layout
from .errors import GalilCommandError, GalilConnectionError, GalilProtocolError, GalilTimeoutError
from .protocol import REJECT, ReplyFramer
from .record import (
    ANALOG_COUNTS_PER_VOLT,
    AXIS_DTYPE,
    AXIS_LETTERS,
    TORQUE_COUNTS_PER_VOLT,
    VELOCITY_SCALE,
    AxisRecord,
    DataRecord,
    check_record,
    decode_record,
    record_dtype,
)

depends_on(__file__, dtypes, record_layout)

#: Per-axis channels of a data-record SampleBlock, with their units.
AXIS_CHANNELS = (
    ("reference_position", "counts"),
    ("motor_position", "counts"),
    ("position_error", "counts"),
    ("velocity", "counts/s"),
    ("torque", "V"),
    ("analog_in", "V"),
    ("switches", "bits"),
    ("stop_code", "code"),
)


def records_to_block(records: list[DataRecord], sample_period: float,
                     stream: str = Stream.DATA_RECORD,
                     first_sample: int | None = None) -> SampleBlock:
    """Columns per axis (``A.motor_position`` …) plus inputs and outputs, timestamped."""
    if not records:
        raise ValueError("no records")
    raw = [r.pack() for r in records]
    byte0, mask = check_record(raw[0]) or (0, 0)
    return array_to_block(raw, byte0, mask, sample_period, stream, first_sample)


#: Where the fields a block needs sit in an axis block (the i4 run is reference position,
#: motor position, position error, aux position, velocity, torque; then analog in; and the
#: switch byte followed by the stop code).
_AXIS_INTS = field_offset(AXIS_DTYPE, "reference_position")
_AXIS_ANALOG = field_offset(AXIS_DTYPE, "analog_code")
_AXIS_SWITCHES = field_offset(AXIS_DTYPE, "switches")
_AXIS_STEP = AXIS_DTYPE.itemsize  # the axis blocks follow one another this far apart


#: the step of a field's record code in its unit (velocity is 64 × TV; torque and analog
#: in are ±10 V in 16 bits): a recorder keeps the codes' worth and gives the floats back
_PER_CODE = {"velocity": 1.0 / VELOCITY_SCALE, "torque": 1.0 / TORQUE_COUNTS_PER_VOLT,
             "analog_in": 1.0 / ANALOG_COUNTS_PER_VOLT}


@lru_cache(maxsize=16)
def _layout(byte0: int, mask: int) -> tuple[tuple[str, ...], tuple[str, ...], np.dtype,
                                             tuple[float | None, ...]]:
    """Channels, units, the record layout and each channel's step per code, for a header."""
    full = record_dtype(byte0, mask)
    letters = [a for a in AXIS_LETTERS if a in field_names(full)]
    channels = ["sample", "inputs", "outputs"]
    units = ["samples", "bits", "bits"]
    per_code: list[float | None] = [None, None, None]
    for a in letters:
        for name, unit in AXIS_CHANNELS:
            channels.append(f"{a}.{name}")
            units.append(unit)
            per_code.append(_PER_CODE.get(name))
    return tuple(channels), tuple(units), full, tuple(per_code)


def array_to_block(raw: list[bytes], byte0: int, mask: int, sample_period: float,
                   stream: str = Stream.DATA_RECORD,
                   first_sample: int | None = None) -> SampleBlock:
    """:func:`records_to_block` for raw records that share header ``byte0, mask``.

    One compiled pass over the joined bytes (:func:`_decode`): a host cycle's few records
    as numpy views cost a dozen array calls a block, more than the decoding itself.
    Sample numbers are unwrapped past their 16-bit wrap from ``first_sample`` (the last
    block's last sample), or from the first record's own number.
    """
    channels, units, full, per_code = _layout(byte0, mask)
    n = len(raw)
    n_axes = (len(channels) - 3) // len(AXIS_CHANNELS)
    general = (np.array([field_offset(full, f) for f in ("sample_number", "inputs", "outputs")])
               if "sample_number" in field_names(full) else np.full(3, -1))
    first = field_offset(full, channels[3].split(".")[0]) if n_axes else 0
    data = np.zeros((n, len(channels)))
    times = np.empty(n)
    _decode(np.frombuffer(b"".join(raw), np.uint8), full.itemsize, general, first, n_axes,
            -1 if first_sample is None else first_sample, sample_period, data, times)
    return SampleBlock(stream, float(times[0]), None, channels, units, data, times,
                       {"raw_scale": per_code})


def warm_up() -> None:
    """Load the compiled record decoder.

    The first call in a process costs up to half a second.
    """
    records_to_block([DataRecord(axes={a: AxisRecord() for a in "ABC"})], 1 / 1024)


@njit(cache=True)
def _le(buf, offset: int, width: int, signed: bool) -> int:
    value = 0
    for b in range(width):
        value |= int(buf[offset + b]) << (8 * b)
    if signed and value >= 1 << (8 * width - 1):
        value -= 1 << (8 * width)
    return value


@njit(cache=True)
def _decode(buf, size: int, general, first: int, n_axes: int, start: int,
            sample_period: float, data, times) -> None:
    """Records (``size`` bytes each) into block rows.

    Sample, inputs, outputs, then per axis :data:`AXIS_CHANNELS`; ``times`` from the unwrapped
    sample numbers.
    """
    step = _AXIS_STEP
    total = previous = 0
    for r in range(data.shape[0]):
        base = r * size
        number = 0  # a record without the general block has no sample number
        if general[0] >= 0:
            number = _le(buf, base + general[0], 2, False)
            data[r, 1] = buf[base + general[1]]
            data[r, 2] = buf[base + general[2]]
        if r == 0:
            total = number if start < 0 else start + ((number - start) & 0xFFFF)
        else:
            total += (number - previous) & 0xFFFF
        previous = number
        data[r, 0] = total
        for k in range(n_axes):
            a = base + first + k * step
            col = 3 + k * 8
            ints = a + _AXIS_INTS
            data[r, col] = _le(buf, ints, 4, True)  # reference position
            data[r, col + 1] = _le(buf, ints + 4, 4, True)  # motor position
            data[r, col + 2] = _le(buf, ints + 8, 4, True)  # position error
            data[r, col + 3] = _le(buf, ints + 16, 4, True) * (1.0 / VELOCITY_SCALE)
            data[r, col + 4] = _le(buf, ints + 20, 4, True) * (1.0 / TORQUE_COUNTS_PER_VOLT)
            data[r, col + 5] = _le(buf, a + _AXIS_ANALOG, 2, True) * (
                1.0 / ANALOG_COUNTS_PER_VOLT)
            data[r, col + 6] = buf[a + _AXIS_SWITCHES]
            data[r, col + 7] = buf[a + _AXIS_SWITCHES + 1]
        times[r] = data[r, 0] * sample_period


class DataRecordStream:
    """Receive ``DR`` records on a UDP handle of the controller at ``host:port``.

    With ``background`` (what a real controller needs) a thread keeps the socket drained
    while the host is busy, so a slow host cycle cannot overflow the kernel's buffer. A
    lockstep host turns it off: there the controller sends nothing while the host works, a
    cycle's records (five at 100 Hz) wait in the socket until :meth:`read_block` drains them,
    and the thread's wake-up on every datagram only took the interpreter from the emulator
    that was sending them.
    """

    def __init__(self, host: str, port: int, samples: int = 2, sample_period: float = 1 / 1024,
                 timeout: float = 2.0, background: bool = True) -> None:
        self.samples = samples
        self.sample_period = sample_period
        self.timeout = timeout
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 8 << 20)
        self.sock.connect((host, port))
        self.received = 0
        self.lost = 0
        self.bad = 0
        #: well-formed datagrams not yet read, with their (header byte 0, axis mask)
        self._raw: deque[tuple[bytes, tuple[int, int]]] = deque()
        self._last: int | None = None
        self._first: int | None = None
        #: host time minus controller time (s), set by :meth:`align`; 0 keeps controller time
        self.time_offset = 0.0
        #: (header bytes, datagram length) → what check_record said of it
        self._layouts: dict[tuple[bytes, int], tuple[int, int] | None] = {}
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self.handle = self._command("WH")
        if not self.handle.startswith("IH"):
            raise GalilProtocolError(f"WH over UDP answered {self.handle!r}")
        self._command(f"DR {samples},{'ABCDEFGH'.index(self.handle[2])}")
        self.sock.settimeout(0.0)  # from here on only drained, never waited on
        # close() writes here to wake the receive thread at once instead of after its
        # select timeout (a fifth of a second off every run's tear-down)
        self._wake, self._waker = socket.socketpair()
        self._thread: threading.Thread | None = None
        if background:
            self._thread = threading.Thread(target=self._receive, name="galil-dr",
                                            daemon=True)
            self._thread.start()

    def _command(self, text: str) -> str:
        self.sock.settimeout(self.timeout)
        self.sock.send(text.encode("ascii") + b"\r")
        framer = ReplyFramer()
        deadline = time.monotonic() + self.timeout
        while not framer.replies:
            if time.monotonic() > deadline:
                raise GalilTimeoutError(text, self.timeout, framer.partial)
            try:
                data = self.sock.recv(65536)
            except TimeoutError:
                continue
            except OSError as exc:
                raise GalilConnectionError(f"UDP {text!r}: {exc}") from exc
            if data[:1] and data[0] & 0x80 and len(data) > 4:
                continue  # a record from an earlier DR: not our reply
            framer.feed(data)
        reply = framer.replies[0]
        if not reply.ok:
            raise GalilCommandError(-1, "rejected over UDP", text)
        return reply.text.strip()

    def _receive(self) -> None:
        """Keep the socket drained while the host is busy elsewhere.

        The thread wakes on the first datagram and takes everything that is waiting, so it
        holds the interpreter once per batch, not once per record; decoding waits for
        :meth:`read_block`, which does it for the whole batch at once.
        """
        while not self._stop.is_set():
            try:
                ready, _, _ = select.select([self.sock, self._wake], [], [], 0.2)
            except (OSError, ValueError):
                return  # closed under us
            if self._wake in ready:
                return
            if ready and self._drain() is None:
                return

    def _drain(self) -> int | None:
        """Move every waiting datagram into the queue; how many, or None if the socket died."""
        n = 0
        with self._lock:
            while True:
                try:
                    data = self.sock.recv(65536)
                except (BlockingIOError, InterruptedError):
                    return n
                except OSError:
                    return None
                if data in (b":", REJECT):
                    continue
                head = (data[:4], len(data))
                if head in self._layouts:
                    layout = self._layouts[head]
                else:  # a header not met before: the full checks, once
                    if len(self._layouts) > 64:  # garbage on the port: keep the cache small
                        self._layouts.clear()
                    layout = self._layouts[head] = check_record(data)
                if layout is None:
                    self.bad += 1
                    continue
                if layout[0] & 4:  # the general block opens with the sample number
                    number = data[4] | data[5] << 8
                    if self._last is not None:
                        step = (number - self._last) & 0xFFFF
                        if step != self.samples:
                            self.lost += max(0, step // self.samples - 1)
                    self._last = number
                self.received += 1
                self._raw.append((data, layout))
                n += 1

    def _take(self) -> tuple[list[bytes], tuple[int, int]] | None:
        """The waiting records that share the first one's layout (a block has one layout)."""
        self._drain()
        with self._lock:
            if not self._raw:
                return None
            layout = self._raw[0][1]
            out = []
            while self._raw and self._raw[0][1] == layout:
                out.append(self._raw.popleft()[0])
        return out, layout

    def read_records(self) -> list[DataRecord]:
        """Every record received since the last call."""
        out = []
        while (taken := self._take()) is not None:
            out += [decode_record(raw) for raw in taken[0]]
        return out

    def align(self, controller_sample: int, host_time: float) -> None:
        """Put the records on the host's time base.

        ``controller_sample`` is the controller's servo-sample counter (``MG TIME``) read at host
        time ``host_time``.

        The data record carries only the counter's low 16 bits, which wrap every 64 s; the
        unwrap then starts from that reading, and every record's time is its sample count
        times the period plus the offset between the two clocks. A real controller has run
        since power-up, so without this the records would be hours from the setpoints.
        """
        low = int(controller_sample) & 0xFFFF
        self._first = low if self._first is None else self._first
        self.time_offset = host_time - low * self.sample_period

    def read_block(self) -> SampleBlock | None:
        """Records since the last call as one SampleBlock (None if nothing arrived)."""
        taken = self._take()
        if taken is None:
            return None
        raw, (byte0, mask) = taken
        block = array_to_block(raw, byte0, mask, self.sample_period, first_sample=self._first)
        self._first = int(block.data[-1, 0])
        if self.time_offset:
            block = block.shifted(self.time_offset)
        return block

    def close(self) -> None:
        """Stop the stream, close its handle on the controller and its socket."""
        if self._stop.is_set():
            return
        self._stop.set()
        with contextlib.suppress(OSError):
            self._waker.send(b"\0")
        if self._thread is not None:
            self._thread.join(timeout=1.0)
        with contextlib.suppress(OSError):  # the controller may already be gone
            self.sock.settimeout(0.5)
            self.sock.send(b"DR 0\r")
            self.sock.send(b"IHS=>-1\r")  # give the handle back, as gclib does at close
        self.sock.close()
        self._wake.close()
        self._waker.close()

    def __enter__(self) -> DataRecordStream:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
