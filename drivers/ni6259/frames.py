"""The DAQ's CAN FD framing: one definition for the driver and the card emulator.

Each card answers on three 11-bit identifiers from its base (Dev1 0x100, Dev2 0x200):

* ``base + 0`` host → card, configuration: the opcode and the sending task's session (u32),
  then the body: RESET, ADD_AI (physical channel, range, terminal configuration), TIMING
  (rate, samples per channel), START, STOP.
* ``base + 1`` card → host, status: the acknowledgement of each configuration frame (the
  opcode, a status code, the session it answers, and for START the stand time of the first
  sample), and unsolicited FIFO overflow reports (to the owning session).

A card is reserved by the session that started it: while it runs, a configuration frame
from any other session is answered RESERVED and changes nothing (DAQmx's −50103, "the
specified resource is reserved"), so a second client on the bus can neither stop nor
reconfigure a running acquisition, and each host takes only the answers to its own frames.
A running task renews the reservation with KEEPALIVE; one not renewed for :data:`LEASE`
seconds of stand time (its host died) may be taken by another session.
* ``base + 2`` card → host, data: 64-byte frames, ``seq`` (u16, per frame), the index of the
  first scan (u32), the scan count and channel count, then up to 28 raw 16-bit codes scan by
  scan. Sequence numbers and scan indices make loss and reordering visible to the host.
"""

from __future__ import annotations

import struct

import numpy as np
from numba import njit

from .. import dtypes
from ..dtypes import field_names, field_offset
from ..numba_cache import depends_on

depends_on(__file__, dtypes)

CONFIG, STATUS, DATA = 0, 1, 2
FRAME_BYTES = 64
DATA_HEADER = struct.Struct("<HIBB")  # seq, first scan index, scans, channels
CODES_PER_FRAME = (FRAME_BYTES - DATA_HEADER.size) // 2  # 28

# configuration opcodes
RESET, ADD_AI, TIMING, START, STOP, KEEPALIVE = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
#: Stand seconds a running card stays reserved for an owner that has sent nothing (its
#: process died): then another session may take it, as DAQmx frees a dead process's task.
LEASE = 3.0
#: How often a running task renews its lease (KEEPALIVE, which the card does not answer).
KEEPALIVE_PERIOD = 1.0
OVERFLOW = 0x80  # card → host: samples lost in the card's FIFO

# status codes in acknowledgements
OK = 0
BAD_CHANNEL = 1
BAD_RANGE = 2
BAD_TERMINAL = 3
RATE_TOO_HIGH = 4
NOT_CONFIGURED = 5
RUNNING = 6
BAD_FRAME = 7
RESERVED = 8

#: The 6259's bipolar input ranges, volts, by range index.
RANGES = (10.0, 5.0, 2.0, 1.0, 0.5, 0.2, 0.1)
#: Terminal configurations on the wire.
TERMINALS = ("RSE", "NRSE", "DIFF")

TIMING_BODY = struct.Struct("<dI")
CONFIG_HEAD = struct.Struct("<BI")  # opcode, session
STATUS_BODY = struct.Struct("<BBIxxd")  # opcode, status, session, pad, value (f64)


def config(opcode: int, body: bytes = b"", session: int = 0) -> bytes:
    """A configuration frame: ``opcode``, ``session`` and its body."""
    return CONFIG_HEAD.pack(opcode, session) + body


def parse_config(data: bytes) -> tuple[int, int, bytes]:
    """Opcode, session and body of a configuration frame (ValueError when too short)."""
    if len(data) < CONFIG_HEAD.size:
        raise ValueError("configuration frame shorter than its header")
    opcode, session = CONFIG_HEAD.unpack_from(data)
    return opcode, session, bytes(data[CONFIG_HEAD.size:])


def add_ai(channel: int, range_index: int, terminal: int, session: int = 0) -> bytes:
    """The frame that adds analog input ``channel`` to the scan list."""
    return config(ADD_AI, bytes([channel, range_index, terminal]), session)


def timing(rate: float, samples_per_channel: int, session: int = 0) -> bytes:
    """The frame that sets the sample clock and the samples per channel."""
    return config(TIMING, TIMING_BODY.pack(rate, samples_per_channel), session)


def status(opcode: int, code: int, value: float = 0.0, session: int = 0) -> bytes:
    """A status frame from the card: ``opcode`` answered with ``code`` and ``value``."""
    return STATUS_BODY.pack(opcode, code, session, value)


def parse_status(data: bytes) -> tuple[int, int, int, float]:
    """Opcode, status code, session and value of a status frame."""
    return STATUS_BODY.unpack_from(bytes(data).ljust(STATUS_BODY.size, b"\0"))


def scans_per_frame(n_channels: int) -> int:
    """Scans of ``n_channels`` codes that fit in one data frame."""
    return max(1, CODES_PER_FRAME // n_channels)


#: A data frame as a numpy record (for packing and parsing many frames at once).
FRAME_DTYPE = np.dtype([("seq", "<u2"), ("first", "<u4"), ("scans", "u1"), ("channels", "u1"),
                        ("codes", "<i2", (CODES_PER_FRAME,))])
assert FRAME_DTYPE.itemsize == FRAME_BYTES
# The compiled codecs read and write frames as u16 words: seq, first (two words), scans |
# channels << 8, then the codes.
assert [field_offset(FRAME_DTYPE, f) for f in field_names(FRAME_DTYPE)] == [0, 2, 6, 7, 8]


def pack_scans(seq: int, first_scan: int, codes: np.ndarray) -> list[bytes]:
    """Cut a (scans, channels) block of codes into data frames, all at once."""
    scans, channels = codes.shape
    if not 1 <= channels <= CODES_PER_FRAME:
        raise ValueError(f"a data frame carries 1 to {CODES_PER_FRAME} channels, not {channels}")
    n = -(-scans // scans_per_frame(channels))
    words = np.zeros(n * (FRAME_BYTES // 2), "<u2")
    _pack_words(seq, first_scan, np.ascontiguousarray(codes, "<i2"), words)
    raw = words.tobytes()
    return [raw[i * FRAME_BYTES : (i + 1) * FRAME_BYTES] for i in range(n)]


@njit(cache=True)
def _pack_words(seq: int, first_scan: int, codes, words) -> None:
    """The frames of :func:`pack_scans` as little-endian u16 words.

    The layout :func:`store_frames` reads; the last frame's unused codes stay zero.
    """
    scans, channels = codes.shape
    per = max(1, CODES_PER_FRAME // channels)
    slot = FRAME_BYTES // 2
    for k in range(words.size // slot):
        w = k * slot
        first = (first_scan + per * k) & 0xFFFFFFFF
        count = min(per, scans - per * k)
        words[w] = (seq + k) & 0xFFFF
        words[w + 1] = first & 0xFFFF
        words[w + 2] = first >> 16
        words[w + 3] = count | (channels << 8)
        for s in range(count):
            for c in range(channels):
                words[w + 4 + s * channels + c] = codes[per * k + s, c] & 0xFFFF


def join_frames(payloads: list[bytes]) -> bytes:
    """Many data frames as one buffer of 64-byte slots (short frames padded with zeros)."""
    size = FRAME_BYTES
    return b"".join(p if len(p) == size else bytes(p)[:size].ljust(size, b"\0")
                    for p in payloads)



@njit(cache=True)
def store_frames(words, n_channels: int, ring, filled, position: int, expected_seq: int,
                 counts) -> tuple[int, int]:
    """Write joined data frames into a task's ring, by scan index.

    ``words``: their bytes as little-endian u16. By index, so the order the frames arrive in does
    not matter.

    Frames that cannot be this task's (channel count, scan count) are skipped. A frame
    whose scans all lie before ``position`` (already read) is late and dropped. A sequence
    number other than one past the previous frame's counts as reordered (``expected_seq``
    is the one the previous call expected; −1 for none). ``counts`` gets ``[reordered,
    late]`` added. Returns (one past the highest scan stored, or −1; the next expected
    sequence number).
    """
    per = CODES_PER_FRAME // n_channels
    size = ring.shape[0]
    slot = FRAME_BYTES // 2
    highest = np.int64(-1)
    expected = np.int64(expected_seq)
    for k in range(words.size // slot):
        w = k * slot
        seq = np.int64(words[w])
        first = np.int64(words[w + 1]) | (np.int64(words[w + 2]) << 16)
        scans = np.int64(words[w + 3]) & 0xFF
        channels = np.int64(words[w + 3]) >> 8
        if channels != n_channels or scans == 0 or scans > per:
            continue
        if expected >= 0 and seq != expected:
            counts[0] += 1
        expected = (seq + 1) & 0xFFFF
        end = first + scans
        if end <= position:
            counts[1] += 1
            continue
        for s in range(scans):
            i = (first + s) % size
            for c in range(n_channels):
                code = np.int64(words[w + 4 + s * n_channels + c])
                ring[i, c] = code - 65536 if code >= 32768 else code
            filled[i] = True
        highest = max(highest, end)
    return int(highest), int(expected)


@njit(cache=True)
def scale_codes(codes, spans, thermocouple_rows, junction_emfs, table_e, table_t, out) -> None:
    """Raw codes (scans × channels) to readings (channels × scans).

    Volts per code for each channel, then the thermocouple rows cold-junction compensated into °C
    (the type T table inverted: T = E⁻¹(E_measured + E(T_cjc))).
    """
    n, n_ch = codes.shape
    for c in range(n_ch):
        for i in range(n):
            out[c, i] = codes[i, c] * spans[c]
    for r in range(thermocouple_rows.size):
        row = thermocouple_rows[r]
        out[row] = np.interp(out[row] + junction_emfs[r], table_e, table_t)


def warm_up() -> None:
    """Load the compiled codecs (the first call in a process costs up to half a second)."""
    payloads = pack_scans(0, 0, np.zeros((3, 2), np.int16))
    ring, filled = np.zeros((8, 2), np.int16), np.zeros(8, bool)
    store_frames(np.frombuffer(join_frames(payloads), "<u2"), 2, ring, filled, 0, -1,
                 np.zeros(2, np.int64))
    table = np.linspace(0.0, 1.0, 3)
    scale_codes(ring[:3], np.ones(2), np.zeros(1, np.int64), np.zeros(1), table, table,
                np.empty((2, 3)))
