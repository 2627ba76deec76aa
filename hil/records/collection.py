"""The paper's data-collection policy (Sec. III.D): what the stand keeps, and at what rate.

Low-rate data for diagnosis is kept continuously: the 1 kHz card, the controller's data
record, the setpoints, everything but the 20 kHz card. The 20 kHz card is kept as snapshots
— ``snapshot_seconds`` every ``snapshot_interval`` — until a fault is detected; then the
channels relevant to the candidate faults (the ``relevant`` table: fault → channels) are kept
continuously for ``triggered_seconds``, starting ``pre_trigger_seconds`` before the detection
so that the onset is in the file. The diagnoser's vibration feature is computed on the 20 kHz
data just after detection, which the triggered stretch holds whole: an offline diagnosis of a
policy recording sees the same samples the online one did.

A snapshot is its own waveform segment (the recorder opens one at every time jump, with its
own start time); the triggered channels go to their own group, ``daq_high.triggered``, which
reads back as the same stream. ``mode = "full"`` keeps everything, as before the policy.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np

from drivers.streams import SampleBlock, Stream
from hil.records.recording import TRIGGERED
from hil.scenario.stand import StandConfig

#: extra seconds of 20 kHz blocks held beyond the pre-trigger: a detection reaches the
#: recorder after the diagnoser has seen the data, up to a few of its hops later
DETECTION_LAG = 10.0


@dataclass(frozen=True)
class CollectionPolicy:
    """What a run records of its fast streams (``[recording]`` of the stand or scenario)."""

    mode: str = "full"  # "full": everything; "paper": snapshots and triggered recording
    snapshot_seconds: float = 1.0
    snapshot_interval: float = 60.0
    pre_trigger_seconds: float = 2.0
    triggered_seconds: float = 20.0
    #: fault → the 20 kHz channels kept once it is a candidate ({actuator}: the watched one)
    relevant: dict[str, tuple[str, ...]] = field(default_factory=dict)
    streams: tuple[str, ...] = (Stream.DAQ_HIGH,)

    @classmethod
    def from_stand(cls, stand: StandConfig) -> CollectionPolicy:
        """The policy from a stand's ``[recording]``."""
        rec = stand.recording
        return cls(mode=rec.policy, snapshot_seconds=rec.snapshot_seconds,
                   snapshot_interval=rec.snapshot_interval,
                   pre_trigger_seconds=rec.pre_trigger_seconds,
                   triggered_seconds=rec.triggered_seconds, relevant=dict(rec.relevant))

    def describe(self) -> str:
        """The policy in words, for the console and the recording."""
        if self.mode == "full":
            return "full rate: every stream continuously"
        return (f"paper (Sec. III.D): low-rate streams continuously; 20 kHz snapshots of "
                f"{self.snapshot_seconds:g} s every {self.snapshot_interval:g} s; on detection, "
                f"the relevant 20 kHz channels for {self.triggered_seconds:g} s from "
                f"{self.pre_trigger_seconds:g} s before it")

    def channels_for(self, candidates: tuple[str, ...], actuator: str) -> tuple[str, ...]:
        """The channels the candidate faults call for, in table order, each once."""
        out: list[str] = []
        for fault in candidates:
            for channel in self.relevant.get(fault, ()):
                name = channel.format(actuator=actuator)
                if name not in out:
                    out.append(name)
        return tuple(out)


def _cut(block: SampleBlock, i0: int, i1: int, channels: tuple[str, ...] | None = None,
         stream: str | None = None) -> SampleBlock:
    """Scans [i0, i1) of a regular block, optionally only some channels, under a new name."""
    cols = list(range(len(block.channels))) if channels is None else [
        block.channels.index(c) for c in channels]
    return SampleBlock(stream or block.stream, block.t0 + i0 / block.rate, block.rate,
                       tuple(block.channels[c] for c in cols),
                       tuple(block.units[c] for c in cols), block.data[i0:i1, cols],
                       meta=block.meta)


class PolicyRecorder:
    """Between the run and its :class:`~hil.records.recording.Recorder`.

    Passes the slow streams on, and keeps of the fast ones what the policy says. Everything else is
    the recorder's.
    """

    def __init__(self, recorder, policy: CollectionPolicy, actuator: str) -> None:
        self._recorder = recorder
        self.policy = policy
        self.actuator = actuator
        self._held: dict[str, deque[SampleBlock]] = {}
        self._snapshots: list[tuple[float, float]] = []  # recorded (start, end), stand time
        self._next_snapshot = 0.0
        self._snapshot_until: float | None = None
        self._triggered: dict[str, tuple[float, float, tuple[str, ...]]] = {}
        self._done_until: dict[str, float] = {}  # end of what the triggered group holds

    def __getattr__(self, name: str):
        return getattr(self._recorder, name)

    def add(self, block: SampleBlock) -> None:
        """Take a block: slow streams go on, fast ones are kept as the policy says."""
        if self.policy.mode == "full" or block.stream not in self.policy.streams or (
                not block.rate):
            self._recorder.add(block)
            return
        held = self._held.setdefault(block.stream, deque())
        held.append(block)
        keep = self.policy.pre_trigger_seconds + DETECTION_LAG
        while held and held[0].t_last < block.t_last - keep:
            held.popleft()
        trig = self._triggered.get(block.stream)
        if trig is not None and block.t_first < trig[1]:
            self._keep_triggered(block, trig)
            return
        self._snapshot(block)

    def _snapshot(self, block: SampleBlock) -> None:
        p = self.policy
        if self._snapshot_until is None and block.t_first >= self._next_snapshot:
            self._snapshot_until = block.t_first + p.snapshot_seconds
            self._snapshots.append((block.t_first, block.t_first))
            self._next_snapshot = (np.floor(block.t_first / p.snapshot_interval) + 1) * (
                p.snapshot_interval)
        if self._snapshot_until is not None:
            self._recorder.add(block)
            start, _ = self._snapshots[-1]
            self._snapshots[-1] = (start, block.t_first + block.n_samples / block.rate)
            if self._snapshots[-1][1] >= self._snapshot_until:
                self._snapshot_until = None

    def _keep_triggered(self, block: SampleBlock, trig) -> None:
        """The block's relevant channels, less what is already held.

        Less what a snapshot or an earlier hand-over already holds: each sample once in the file, as
        the diagnoser saw it once.
        """
        start, end, channels = trig
        channels = tuple(c for c in channels if c in block.channels)
        if not channels:
            return
        times = block.t0 + np.arange(block.n_samples) / block.rate
        half = 0.5 / block.rate
        keep = (times >= start - half) & (times < end - half)
        keep &= times >= self._done_until.get(block.stream, -np.inf) - half
        for s0, s1 in self._snapshots:
            keep &= ~((times >= s0 - half) & (times < s1 - half))
        edges = np.flatnonzero(np.diff(np.concatenate(([0], keep.view(np.int8), [0]))))
        for i0, i1 in zip(edges[::2], edges[1::2], strict=True):
            self._recorder.add(_cut(block, int(i0), int(i1), channels,
                                    block.stream + TRIGGERED))
        if keep.any():
            self._done_until[block.stream] = float(times[np.flatnonzero(keep)[-1]] + 2 * half)

    def event(self, t: float, kind: str, text: str, candidates: tuple[str, ...] = ()) -> None:
        """An event to the recorder; a detection triggers the policy's capture."""
        self._recorder.event(t, kind, text)
        if self.policy.mode != "full" and kind.endswith(".detection"):
            self.trigger(t, candidates)

    def trigger(self, t: float, candidates: tuple[str, ...]) -> None:
        """A fault detected at stand time ``t``: keep its relevant channels.

        From ``pre_trigger_seconds`` before it, out of the blocks still held.
        """
        channels = self.policy.channels_for(candidates, self.actuator)
        if not channels:
            return
        p = self.policy
        self._recorder.event(t, "recording.triggered",
                             f"20 kHz {', '.join(channels)} from {t - p.pre_trigger_seconds:.1f}"
                             f" s to {t + p.triggered_seconds:.1f} s")
        self._snapshot_until = None  # the triggered stretch takes over from a snapshot
        for stream, held in self._held.items():
            old = self._triggered.get(stream)
            start = t - p.pre_trigger_seconds
            if old is not None and old[1] > start:  # a second detection extends the first
                start = old[0]
                channels = tuple(dict.fromkeys(old[2] + channels))
            trig = (start, t + p.triggered_seconds, channels)
            self._triggered[stream] = trig
            for block in held:
                self._keep_triggered(block, trig)


__all__ = ["CollectionPolicy", "PolicyRecorder"]
