"""From driver streams to the diagnoser's frames: one row per 10 ms of the watched actuator.

The streams arrive at their own rates (Galil data records at 64–512 Hz, the 1 kHz card, the
20 kHz card, the 100 Hz setpoints) and in blocks of their own sizes. The observers want one
time base, so the builder bins every signal onto a 100 Hz grid — a bin mean where the signal
has at least two samples per bin (it averages the noise away), interpolation at the bin centre
where it is sparser or irregular — and
emits a frame only once every signal has reached it, so a late stream delays frames rather
than leaving holes. The accelerometer is kept raw in a ring: its features need the 20 kHz
waveform, and only when an ambiguity group asks for them.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from drivers.streams import SampleBlock, Stream

FRAME_RATE = 100.0  # Hz
#: A sample this close to a bin edge (in bins) counts as on it: 10 ns at 100 Hz, far below
#: the 50 µs of the fastest card, far above a time's rounding.
EDGE_TOLERANCE = 1e-6
#: The frame's columns, in the units the models use. ``load_current`` and ``load_position`` are
#: the load actuator's motor current and its own nut's travel, Model 2's load input (the
#: paper's eq. 6).
COLUMNS = ("position", "current", "load", "temperature", "command", "load_current",
           "load_position")


@dataclass(frozen=True)
class Signal:
    """Where one frame column comes from: a stream, a channel and the scale to SI units."""

    stream: str
    channel: str
    scale: float = 1.0


@dataclass(frozen=True)
class Wiring:
    """The watched actuator's signals, by stream and channel name.

    The defaults are the FLEA stand's faulty actuator (Galil axis B, Dev1 and Dev2 channels);
    :func:`wiring_for` builds the same for any axis and thermocouple.
    """

    position: Signal = Signal(Stream.DATA_RECORD, "B.motor_position", 1 / 2.0e6)  # counts → m
    current: Signal = Signal(Stream.DATA_RECORD, "B.analog_in", 1.0)  # V → A (1 V/A)
    load: Signal = Signal(Stream.DAQ_LOW, "load_cell", 1 / 0.02)  # V → N
    temperature: Signal = Signal(Stream.DAQ_LOW, "tc_housing_faulty")
    command: Signal = Signal(Stream.SETPOINTS, "position_setpoint")
    accel: Signal = Signal(Stream.DAQ_HIGH, "accel_faulty", 1 / 0.1)  # V → g
    #: the load actuator's current monitor and encoder (axis C); None where they are not
    #: wired, and then the column is NaN and only Model 1 can run
    load_current: Signal | None = Signal(Stream.DATA_RECORD, "C.analog_in", 1.0)  # V → A
    load_position: Signal | None = Signal(Stream.DATA_RECORD, "C.motor_position", 1 / 2.0e6)

    def signals(self) -> dict[str, Signal]:
        """Every wired column's signal, by name."""
        return {name: getattr(self, name) for name in COLUMNS if getattr(self, name) is not None}


def wiring_for(axis: str, role: str, counts_per_metre: float, amps_per_volt: float,
               newtons_per_volt: float, g_per_volt: float, load_axis: str = "C") -> Wiring:
    """The wiring of a test actuator: its axis, role, the load's axis and the stand's scales."""
    return Wiring(Signal(Stream.DATA_RECORD, f"{axis}.motor_position", 1 / counts_per_metre),
                  Signal(Stream.DATA_RECORD, f"{axis}.analog_in", amps_per_volt),
                  Signal(Stream.DAQ_LOW, "load_cell", newtons_per_volt),
                  Signal(Stream.DAQ_LOW, f"tc_housing_{role}"),
                  Signal(Stream.SETPOINTS, "position_setpoint"),
                  Signal(Stream.DAQ_HIGH, f"accel_{role}", g_per_volt),
                  Signal(Stream.DATA_RECORD, f"{load_axis}.analog_in", amps_per_volt),
                  Signal(Stream.DATA_RECORD, f"{load_axis}.motor_position", 1 / counts_per_metre))


@dataclass
class Frames:
    """A run of frames: ``t`` and one array per column (NaN where a stream had a gap)."""

    t: np.ndarray
    columns: dict[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self) -> None:
        # a column nobody wired (or frames made before it existed) reads as a gap
        for name in COLUMNS:
            if name not in self.columns:
                self.columns[name] = np.full(self.t.shape, np.nan)

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    def __len__(self) -> int:
        return int(self.t.size)

    def select(self, where) -> Frames:
        """The frames a slice or boolean mask picks, every column alike."""
        return Frames(self.t[where], {c: v[where] for c, v in self.columns.items()})

    @staticmethod
    def join(parts: Sequence[Frames]) -> Frames:
        """Frames one after another."""
        if not parts:
            return Frames(np.zeros(0), {c: np.zeros(0) for c in COLUMNS})
        return Frames(np.concatenate([p.t for p in parts]),
                      {c: np.concatenate([p.columns[c] for p in parts]) for c in COLUMNS})


class _Pending:
    """Samples of one signal not yet turned into frames."""

    def __init__(self) -> None:
        self.t = np.zeros(0)
        self.v = np.zeros(0)

    def add(self, t: np.ndarray, v: np.ndarray) -> None:
        self.t = np.concatenate([self.t, t])
        self.v = np.concatenate([self.v, v])

    @property
    def last(self) -> float:
        return float(self.t[-1]) if self.t.size else -np.inf


class AccelRing:
    """The last ``seconds`` of the 20 kHz accelerometer, for the lazy features."""

    def __init__(self, seconds: float = 60.0, rate: float = 20000.0) -> None:
        self.size = int(seconds * rate)
        self.t = np.full(self.size, np.nan)
        self.v = np.zeros(self.size)
        self.n = 0

    def add(self, t: np.ndarray, v: np.ndarray) -> None:
        """Add samples (the oldest go once the ring is full)."""
        if t.size > self.size:
            t, v = t[-self.size:], v[-self.size:]
        k = (self.n + np.arange(t.size)) % self.size
        self.t[k] = t
        self.v[k] = v
        self.n += t.size

    def window(self, t0: float, t1: float) -> tuple[np.ndarray, np.ndarray]:
        """Samples with ``t0 <= t < t1``, in time order."""
        keep = (self.t >= t0) & (self.t < t1)
        order = np.argsort(self.t[keep])
        return self.t[keep][order], self.v[keep][order]


class FrameBuilder:
    """Feed it blocks in any order of streams; take frames as soon as all signals have them."""

    def __init__(self, wiring: Wiring | None = None, rate: float = FRAME_RATE,
                 accel_seconds: float = 60.0) -> None:
        self.wiring = wiring or Wiring()
        self.dt = 1.0 / rate
        self._signals = self.wiring.signals()
        self._pending = {name: _Pending() for name in self._signals}
        self._next: int | None = None  # index of the next frame's bin (its start / dt)
        self.accel = AccelRing(accel_seconds)
        self._index: dict[tuple[str, tuple[str, ...]], dict[str, int]] = {}
        #: per signal, bin means (True) or interpolation, fixed by its stream's rate when its
        #: first block comes (a timestamped stream's by the spacing of its first three
        #: samples): decided per chunk instead, a 128 Hz data record (one or two records a
        #: bin) was averaged in some chunks and interpolated in others, and the frames depended
        #: on how the blocks had been cut. A 512 Hz record is averaged: interpolated at the bin
        #: centres, it sampled the current's ripple from the 100 Hz setpoints at one phase,
        #: 0.13 A high on every stroke one way and low the other, which read as friction.
        self._mean: dict[str, bool] = {}

    def add(self, block: SampleBlock) -> None:
        """Take a block: the columns of the frame's signals it carries."""
        columns = self._index.get((block.stream, block.channels))
        if columns is None:
            columns = {name: block.channels.index(s.channel)
                       for name, s in self._signals.items()
                       if s.stream == block.stream and s.channel in block.channels}
            self._index[(block.stream, block.channels)] = columns
        times = None
        for name, c in columns.items():
            times = block.times() if times is None else times
            pending = self._pending[name]
            pending.add(times, block.data[:, c] * self._signals[name].scale)
            if name not in self._mean:
                rate = block.rate
                if rate is None and pending.t.size >= 3:  # timestamped: by its spacing
                    rate = 1.0 / max(float(np.median(np.diff(pending.t))), 1e-12)
                if rate is not None:
                    self._mean[name] = rate * self.dt >= 2.0
        a = self.wiring.accel
        if block.stream == a.stream and a.channel in block.channels:
            times = block.times() if times is None else times
            self.accel.add(times, block.data[:, block.channels.index(a.channel)] * a.scale)

    def take(self) -> Frames:
        """All frames every signal has reached since the last call (possibly none)."""
        pend = self._pending
        if any(p.t.size == 0 for p in pend.values()) or len(self._mean) < len(pend):
            return Frames.join([])
        if self._next is None:
            first = max(p.t[0] for p in pend.values())
            self._next = int(np.ceil(first / self.dt - EDGE_TOLERANCE))
        reach = min(p.last for p in pend.values())
        n = int(np.floor(reach / self.dt + EDGE_TOLERANCE)) - self._next
        if n <= 0:
            return Frames.join([])
        # edges from whole bin numbers, and a sample on an edge (the 1 kHz card has one on
        # every edge) always in the later bin: a sample's time carries a rounding of its
        # own that depends on where its block began, and which bin it fell in did too
        edges = (self._next + np.arange(n + 1)) * self.dt
        centres = edges[:-1] + self.dt / 2
        columns: dict[str, np.ndarray] = {}
        for name, p in pend.items():
            columns[name] = _bin(p.t, p.v, edges, centres, self._mean[name])
            keep = p.t >= edges[-1] - 2 * self.dt  # a little overlap for the interpolation
            p.t, p.v = p.t[keep], p.v[keep]
        self._next += n
        return Frames(centres, columns)


def _bin(t: np.ndarray, v: np.ndarray, edges: np.ndarray, centres: np.ndarray,
         mean: bool) -> np.ndarray:
    """Bin means of the finite samples, or linear interpolation at the centres.

    NaN for a bin with none: a transfer gap stays a gap.
    """
    good = np.isfinite(v)
    if mean:
        cut = edges - EDGE_TOLERANCE * (edges[1] - edges[0])  # on an edge: the later bin
        lo = np.searchsorted(t, cut[:-1], side="left")
        hi = np.searchsorted(t, cut[1:], side="left")
        cs = np.concatenate([[0.0], np.cumsum(np.where(good, v, 0.0))])
        cn = np.concatenate([[0], np.cumsum(good)])
        sums = cs[hi] - cs[lo]
        n = cn[hi] - cn[lo]
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(n > 0, sums / np.maximum(n, 1), np.nan)
    if good.sum() < 2:
        return np.full(len(centres), np.nan)
    return np.interp(centres, t[good], v[good])
