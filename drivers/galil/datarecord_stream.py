"""``DR`` streaming: data records over UDP, decoded into SampleBlocks.

The host opens a UDP socket to the controller, asks ``WH`` over it to learn which Ethernet
handle that socket holds, and sends ``DR n,handle`` on it: from then on the controller sends
one record per datagram every ``n`` servo samples. Sample numbers (a 16-bit servo-tick
counter) are unwrapped into a time base, and a gap between consecutive records is counted
as lost records, never hidden.
"""

from __future__ import annotations

import contextlib
import socket
import threading
import time
from collections import deque

import numpy as np

from ..streams import SampleBlock
from .errors import GalilCommandError, GalilConnectionError, GalilProtocolError, GalilTimeoutError
from .protocol import REJECT, ReplyFramer
from .record import DataRecord, decode_record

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
                     stream: str = "galil.dr", first_sample: int | None = None) -> SampleBlock:
    """Columns per axis (``A.motor_position`` …) plus inputs and outputs, timestamped."""
    if not records:
        raise ValueError("no records")
    letters = sorted(records[0].axes)
    channels = ["sample", "inputs", "outputs"]
    units = ["samples", "bits", "bits"]
    for a in letters:
        for name, unit in AXIS_CHANNELS:
            channels.append(f"{a}.{name}")
            units.append(unit)
    data = np.empty((len(records), len(channels)))
    samples = unwrap_samples([r.sample_number for r in records], first_sample)
    for i, r in enumerate(records):
        row = [samples[i], r.inputs[0], r.outputs[0]]
        for a in letters:
            x = r.axes[a]
            row += [x.reference_position, x.motor_position, x.position_error, x.velocity,
                    x.torque, x.analog_in, x.switches, x.stop_code]
        data[i] = row
    times = np.asarray(samples, dtype=float) * sample_period
    return SampleBlock(stream, float(times[0]), None, tuple(channels), tuple(units), data, times)


def unwrap_samples(numbers: list[int], start: int | None = None) -> list[int]:
    """Undo the 16-bit wrap of the record's sample number."""
    out = []
    prev = start
    for n in numbers:
        full = n if prev is None else prev + (n - prev & 65535)
        out.append(full)
        prev = full
    return out


class DataRecordStream:
    """Receive ``DR`` records on a UDP handle of the controller at ``host:port``."""

    def __init__(self, host: str, port: int, samples: int = 2, sample_period: float = 1 / 1024,
                 timeout: float = 2.0) -> None:
        self.samples = samples
        self.sample_period = sample_period
        self.timeout = timeout
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 8 << 20)
        self.sock.connect((host, port))
        self.received = 0
        self.lost = 0
        self.bad = 0
        self._records: deque[DataRecord] = deque()
        self._last: int | None = None
        self._first: int | None = None
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self.handle = self._command("WH")
        if not self.handle.startswith("IH"):
            raise GalilProtocolError(f"WH over UDP answered {self.handle!r}")
        self._command(f"DR {samples},{'ABCDEFGH'.index(self.handle[2])}")
        self._thread = threading.Thread(target=self._receive, name="galil-dr", daemon=True)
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
        self.sock.settimeout(0.2)
        while not self._stop.is_set():
            try:
                data = self.sock.recv(65536)
            except TimeoutError:
                continue
            except OSError:
                return
            if data in (b":", REJECT):
                continue
            try:
                rec = decode_record(data)
            except GalilProtocolError:
                self.bad += 1
                continue
            with self._lock:
                if self._last is not None:
                    step = (rec.sample_number - self._last) & 0xFFFF
                    if step != self.samples:
                        self.lost += max(0, step // self.samples - 1)
                self._last = rec.sample_number
                self.received += 1
                self._records.append(rec)

    def read_records(self) -> list[DataRecord]:
        """Every record received since the last call."""
        with self._lock:
            out = list(self._records)
            self._records.clear()
        return out

    def read_block(self) -> SampleBlock | None:
        """Records since the last call as one SampleBlock (None if nothing arrived)."""
        records = self.read_records()
        if not records:
            return None
        block = records_to_block(records, self.sample_period, first_sample=self._first)
        self._first = int(block.data[-1, 0])
        return block

    def close(self) -> None:
        if self._stop.is_set():
            return
        self._stop.set()
        self._thread.join(timeout=1.0)
        with contextlib.suppress(OSError):  # the controller may already be gone
            self.sock.settimeout(0.5)
            self.sock.send(b"DR 0\r")
        self.sock.close()

    def __enter__(self) -> DataRecordStream:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
