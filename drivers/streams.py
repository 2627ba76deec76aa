"""The one data type every measured stream travels as: :class:`SampleBlock`.

Drivers produce blocks, the bridge fans them out and records them, the replayer reads them
back and reasoning consumes them. Keeping the type this small (a name, a time base, channel
names and units, one 2-D array) is what lets a recording replayed through the same interface
give reasoning bit-identical input to the live run.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np


class Stream:
    """The stand's streams by the names they are recorded under.

    One spelling for the drivers that make them, the bridge that records them and the reasoning that
    reads them.
    """

    DATA_RECORD = "galil.dr"  # the DMC-4030's data records
    DAQ_LOW = "daq_low"  # Dev1, 1 kHz: load cell, thermocouples
    DAQ_HIGH = "daq_high"  # Dev2, 20 kHz: accelerometers
    SETPOINTS = "setpoints"  # what the loop commanded


@dataclass(frozen=True, eq=False)
class SampleBlock:
    """A contiguous run of samples of one stream.

    ``data`` has shape ``(n_samples, n_channels)``. A regular stream gives ``rate`` (Hz) and
    the time of its first sample ``t0``; an irregular one (Galil data records with losses,
    MAVLink messages) gives explicit ``timestamps`` and ``rate=None``. Times are seconds on
    the stand's clock (or vehicle time for aircraft streams), never receive time.
    """

    stream: str
    t0: float
    rate: float | None
    channels: tuple[str, ...]
    units: tuple[str, ...]
    data: np.ndarray
    timestamps: np.ndarray | None = None
    meta: dict[str, object] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.data.ndim != 2:
            raise ValueError(f"{self.stream}: data must be 2-D (n_samples, n_channels)")
        if self.data.shape[1] != len(self.channels):
            raise ValueError(
                f"{self.stream}: {self.data.shape[1]} columns for {len(self.channels)} channels"
            )
        if len(self.units) != len(self.channels):
            raise ValueError(f"{self.stream}: one unit per channel is required")
        if self.rate is None and self.timestamps is None:
            raise ValueError(f"{self.stream}: give a rate or explicit timestamps")
        if self.timestamps is not None and len(self.timestamps) != self.data.shape[0]:
            raise ValueError(f"{self.stream}: one timestamp per sample is required")

    @property
    def n_samples(self) -> int:
        """Samples (rows) in the block."""
        return int(self.data.shape[0])

    def shifted(self, dt: float) -> SampleBlock:
        """The same samples ``dt`` seconds later: one device's clock put on another's."""
        times = None if self.timestamps is None else self.timestamps + dt
        return SampleBlock(self.stream, self.t0 + dt, self.rate, self.channels, self.units,
                           self.data, times, self.meta)

    @property
    def t_first(self) -> float:
        """Time of the first sample (s), without building every sample's time."""
        return float(self.timestamps[0]) if self.timestamps is not None else float(self.t0)

    @property
    def t_last(self) -> float:
        """Time of the last sample (s), without building every sample's time."""
        if self.timestamps is not None:
            return float(self.timestamps[-1])
        assert self.rate is not None
        return float(self.t0) + (self.n_samples - 1) / self.rate

    def times(self) -> np.ndarray:
        """Time of every sample, seconds."""
        if self.timestamps is not None:
            return np.asarray(self.timestamps, dtype=float)
        assert self.rate is not None
        return self.t0 + np.arange(self.n_samples) / self.rate

    def column(self, channel: str) -> np.ndarray:
        """One channel's samples by name."""
        try:
            return self.data[:, self.channels.index(channel)]
        except ValueError:
            raise KeyError(f"{self.stream} has no channel {channel!r}") from None

    def same_as(self, other: SampleBlock) -> bool:
        """Bit-identical content (what a replayed recording must give)."""
        if (self.stream, self.t0, self.rate, self.channels, self.units) != (
            other.stream,
            other.t0,
            other.rate,
            other.channels,
            other.units,
        ):
            return False
        if self.data.dtype != other.data.dtype or not np.array_equal(self.data, other.data,
                                                                     equal_nan=True):
            return False
        if (self.timestamps is None) != (other.timestamps is None):
            return False
        return self.timestamps is None or (
            other.timestamps is not None and np.array_equal(self.timestamps, other.timestamps))


def concatenate(blocks: Sequence[SampleBlock]) -> SampleBlock:
    """Join consecutive blocks of one stream into one (for tests, reports and reasoning)."""
    if not blocks:
        raise ValueError("no blocks to concatenate")
    first = blocks[0]
    data = np.concatenate([b.data for b in blocks], axis=0)
    timestamps = None
    if first.timestamps is not None or any(b.timestamps is not None for b in blocks):
        timestamps = np.concatenate([b.times() for b in blocks])
        rate = None
    else:
        rate = first.rate
    return SampleBlock(
        first.stream, first.t0, rate, first.channels, first.units, data, timestamps,
        dict(first.meta),
    )


def _joined(group: list[SampleBlock]) -> tuple[float, SampleBlock]:
    return group[-1].t_last, group[0] if len(group) == 1 else concatenate(group)


def _continues(prev: SampleBlock, b: SampleBlock) -> bool:
    """Whether ``b`` carries on where ``prev`` ended.

    The same channels, and for a regular stream the same rate with no gap.
    """
    if prev.channels != b.channels:
        return False
    if prev.timestamps is not None or b.timestamps is not None:
        return True
    return prev.rate == b.rate and prev.rate is not None and abs(
        b.t0 - (prev.t0 + prev.n_samples / prev.rate)) < 0.5 / prev.rate


def coalesce(blocks: Sequence[SampleBlock], span: float) -> list[SampleBlock]:
    """The blocks of many streams, in time order, joined per stream into ``span`` s blocks.

    Offline consumers pay their per-block cost once per span instead of once per driver read (a
    Galil data record block holds 10 ms). A block that does not continue the one before it (another
    channel set, or a gap in a regular stream) starts a new block. The result is ordered by each
    block's last sample, as a live run delivers.
    """
    by_stream: dict[str, list[SampleBlock]] = {}
    for b in blocks:
        if b.n_samples:
            by_stream.setdefault(b.stream, []).append(b)
    out: list[tuple[float, SampleBlock]] = []
    for stream_blocks in by_stream.values():
        stream_blocks.sort(key=lambda b: b.t_last)
        group: list[SampleBlock] = []
        start = 0.0
        for b in stream_blocks:
            if group and not _continues(group[-1], b):
                out.append(_joined(group))
                group = []
            if not group:
                start = b.t_first
            group.append(b)
            if b.t_last - start >= span:
                out.append(_joined(group))
                group = []
        if group:
            out.append(_joined(group))
    out.sort(key=lambda pair: pair[0])
    return [b for _, b in out]
