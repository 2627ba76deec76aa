"""The DMC-40x0 data record: the binary snapshot ``QR`` returns and ``DR`` streams.

Layout (little-endian, packed) from gclib's ``GDataRecord4000``, which EPICS and TMT agree
with: a 4-byte header, a 52-byte general block (``I``), a 16-byte S block (contour and S
plane), a 10-byte T block, then 36 bytes per axis. A DMC-4030 with every block is
4 + 52 + 16 + 10 + 3·36 = 190 bytes, header ``87 07 BE 00``.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from .errors import GalilProtocolError

HEADER = struct.Struct("<BBH")
GENERAL = struct.Struct("<H10B10B8h8BBB4B")  # sample number … amplifier status
S_BLOCK = struct.Struct("<IHHHiH")  # contour count, contour buffer, S plane
T_BLOCK = struct.Struct("<HHiH")  # T plane
AXIS = struct.Struct("<HBBiiiiiihBBi")
AXIS_LETTERS = "ABCDEFGH"

assert GENERAL.size == 52 and S_BLOCK.size + T_BLOCK.size == 26 and AXIS.size == 36

#: Torque field: ±32768 counts of the 16-bit DAC span ±10 V (20 V / 65536 per count).
TORQUE_COUNTS_PER_VOLT = 32768 / 10.0
#: Analog input field with AQ2 (±10 V, the default): 32768 / 10 counts per volt.
ANALOG_COUNTS_PER_VOLT = 32768 / 10.0
#: The velocity field is 64 × TV (counts/s).
VELOCITY_SCALE = 64

# Axis status word bits (DMC-41x3 user manual p.55; EPICS Init4000).
STATUS_MOVING = 1 << 15
STATUS_PA_PR = 1 << 14
STATUS_PA_ONLY = 1 << 13
STATUS_HOMING = 1 << 11
STATUS_NEGATIVE = 1 << 7
STATUS_CONTOUR = 1 << 6
STATUS_SLEWING = 1 << 5
STATUS_STOPPING = 1 << 4
STATUS_FINAL_DECEL = 1 << 3
STATUS_MOTOR_OFF = 1 << 0

# Axis switch byte bits. As with TS, a limit bit reads 1 while the switch is inactive.
SWITCH_LATCH_OCCURRED = 1 << 7
SWITCH_LATCH_INPUT = 1 << 6
SWITCH_FORWARD_LIMIT = 1 << 3
SWITCH_REVERSE_LIMIT = 1 << 2
SWITCH_HOME = 1 << 1
SWITCH_STEPPER = 1 << 0


@dataclass
class AxisRecord:
    """One axis's 36 bytes, in controller units (counts, counts/s, raw torque code)."""

    status: int = 0
    switches: int = 0
    stop_code: int = 0
    reference_position: int = 0
    motor_position: int = 0
    position_error: int = 0
    aux_position: int = 0
    velocity_x64: int = 0
    torque_code: int = 0
    analog_code: int = 0
    hall: int = 0
    reserved: int = 0
    user_variable: int = 0

    @property
    def velocity(self) -> float:
        """Filtered velocity, counts/s (``TV``)."""
        return self.velocity_x64 / VELOCITY_SCALE

    @property
    def torque(self) -> float:
        """Motor command, volts (``TT``)."""
        return self.torque_code / TORQUE_COUNTS_PER_VOLT

    @property
    def analog_in(self) -> float:
        """The axis's analog input, volts (AQ2 scaling)."""
        return self.analog_code / ANALOG_COUNTS_PER_VOLT

    def pack(self) -> bytes:
        """The axis block as the record's bytes."""
        return AXIS.pack(
            self.status & 0xFFFF, self.switches & 0xFF, self.stop_code & 0xFF,
            self.reference_position, self.motor_position, self.position_error,
            self.aux_position, self.velocity_x64, self.torque_code, self.analog_code,
            self.hall & 0xFF, self.reserved & 0xFF, self.user_variable,
        )


@dataclass
class DataRecord:
    """A decoded data record; absent blocks keep their defaults."""

    sample_number: int = 0
    inputs: list[int] = field(default_factory=lambda: [0] * 10)
    outputs: list[int] = field(default_factory=lambda: [0] * 10)
    handle_status: list[int] = field(default_factory=lambda: [0] * 8)
    error_code: int = 0
    thread_status: int = 0
    amplifier_status: tuple[int, int, int, int] = (0, 0, 0, 0)
    contour_segments: int = 0
    contour_buffer: int = 0
    s_plane: tuple[int, int, int, int] = (0, 0, 0, 0)
    t_plane: tuple[int, int, int, int] = (0, 0, 0, 0)
    axes: dict[str, AxisRecord] = field(default_factory=dict)
    has_general: bool = True
    has_s: bool = True
    has_t: bool = True

    def pack(self) -> bytes:
        """Encode as the controller sends it (header bits and size from the blocks present)."""
        body = bytearray()
        if self.has_general:
            body += GENERAL.pack(
                self.sample_number & 0xFFFF, *self.inputs, *self.outputs, *([0] * 8),
                *self.handle_status, self.error_code & 0xFF, self.thread_status & 0xFF,
                *self.amplifier_status,
            )
        if self.has_s:
            body += S_BLOCK.pack(self.contour_segments, self.contour_buffer, *self.s_plane)
        if self.has_t:
            body += T_BLOCK.pack(*self.t_plane)
        mask = 0
        for letter, axis in self.axes.items():
            mask |= 1 << AXIS_LETTERS.index(letter)
            body += axis.pack()
        byte0 = 0x80 | (self.has_general << 2) | (self.has_t << 1) | int(self.has_s)
        return HEADER.pack(byte0, mask, HEADER.size + len(body)) + bytes(body)


def record_size(n_axes: int, general: bool = True, s: bool = True, t: bool = True) -> int:
    """Size in bytes of a record with these blocks (190 for a full DMC-4030 record)."""
    return HEADER.size + GENERAL.size * general + S_BLOCK.size * s + T_BLOCK.size * t + (
        AXIS.size * n_axes
    )


def decode_record(data: bytes) -> DataRecord:
    """Decode one record; the header says which blocks are present and how long it is."""
    if len(data) < HEADER.size:
        raise GalilProtocolError(f"data record too short: {len(data)} bytes")
    byte0, mask, size = HEADER.unpack_from(data)
    if not byte0 & 0x80:
        raise GalilProtocolError(f"not a data record header: {data[:4].hex(' ')}")
    if size != len(data):
        raise GalilProtocolError(f"data record says {size} bytes, got {len(data)}")
    rec = DataRecord(has_general=bool(byte0 & 4), has_t=bool(byte0 & 2), has_s=bool(byte0 & 1))
    off = HEADER.size
    letters = [a for i, a in enumerate(AXIS_LETTERS) if mask & (1 << i)]
    expected = record_size(len(letters), rec.has_general, rec.has_s, rec.has_t)
    if expected != size:
        raise GalilProtocolError(f"header {data[:4].hex(' ')} implies {expected} bytes")
    if rec.has_general:
        g = GENERAL.unpack_from(data, off)
        rec.sample_number = g[0]
        rec.inputs = list(g[1:11])
        rec.outputs = list(g[11:21])
        rec.handle_status = list(g[29:37])
        rec.error_code, rec.thread_status = g[37], g[38]
        rec.amplifier_status = tuple(g[39:43])
        off += GENERAL.size
    if rec.has_s:
        s = S_BLOCK.unpack_from(data, off)
        rec.contour_segments, rec.contour_buffer = s[0], s[1]
        rec.s_plane = tuple(s[2:])
        off += S_BLOCK.size
    if rec.has_t:
        rec.t_plane = T_BLOCK.unpack_from(data, off)
        off += T_BLOCK.size
    for letter in letters:
        rec.axes[letter] = AxisRecord(*AXIS.unpack_from(data, off))
        off += AXIS.size
    return rec


#: One axis block as a numpy record: the same 36 bytes as :data:`AXIS`.
AXIS_DTYPE = np.dtype([
    ("status", "<u2"), ("switches", "u1"), ("stop_code", "u1"),
    ("reference_position", "<i4"), ("motor_position", "<i4"), ("position_error", "<i4"),
    ("aux_position", "<i4"), ("velocity_x64", "<i4"), ("torque_code", "<i4"),
    ("analog_code", "<i2"), ("hall", "u1"), ("reserved", "u1"), ("user_variable", "<i4"),
])
assert AXIS_DTYPE.itemsize == AXIS.size


@lru_cache(maxsize=64)
def record_dtype(byte0: int, mask: int) -> np.dtype:
    """The numpy layout of records with this header (the blocks present, the axes).

    ``DR`` sends hundreds of records a second, all with one header: decoding them as one
    array costs what decoding a single one field by field does.
    """
    fields: list = [("byte0", "u1"), ("mask", "u1"), ("size", "<u2")]
    if byte0 & 4:
        fields += [("sample_number", "<u2"), ("inputs", "u1", (10,)), ("outputs", "u1", (10,)),
                   ("reserved", "<i2", (8,)), ("handle_status", "u1", (8,)),
                   ("error_code", "u1"), ("thread_status", "u1"),
                   ("amplifier_status", "u1", (4,))]
    if byte0 & 1:
        fields.append(("s_block", f"V{S_BLOCK.size}"))
    if byte0 & 2:
        fields.append(("t_block", f"V{T_BLOCK.size}"))
    fields += [(a, AXIS_DTYPE) for i, a in enumerate(AXIS_LETTERS) if mask & (1 << i)]
    dtype = np.dtype(fields)
    letters = [a for i, a in enumerate(AXIS_LETTERS) if mask & (1 << i)]
    assert dtype.itemsize == record_size(len(letters), bool(byte0 & 4), bool(byte0 & 1),
                                         bool(byte0 & 2))
    return dtype


def check_record(data: bytes) -> tuple[int, int] | None:
    """(header byte 0, axis mask) of a well-formed record, or None for anything else.

    The checks :func:`decode_record` makes, without decoding: what a receiver needs to
    keep a datagram or count it as bad.
    """
    if len(data) < HEADER.size:
        return None
    byte0, mask, size = HEADER.unpack_from(data)
    if not byte0 & 0x80 or size != len(data):
        return None
    if record_dtype(byte0, mask).itemsize != size:
        return None
    return byte0, mask

