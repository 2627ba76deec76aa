"""The prognoser inside the bridge, on a worker thread.

Fed the health feature, armed by the diagnosis, run on a worker thread so a prediction (a few
hundred milliseconds of GP fitting) never holds up the control loop, and turned into a prediction
stream for the status line, the recording and the report.

Predictions are made at fixed stand times (every ``PrognosisConfig``-independent
``interval`` seconds after the trigger), each from the history up to its own time, so a
lockstep run gives the same predictions however fast the worker is. In lockstep every
scheduled prediction is kept (the worker may lag; the run's end waits for the queue); in
real time a prediction still in progress when the next falls due makes the next one skipped.
"""

from __future__ import annotations

from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from drivers.streams import SampleBlock, Stream
from reasoning.prognosis import GPPrognoser, Prediction, PrognosisConfig

PREDICTION_CHANNELS = ("t_p", "eol_mean", "eol_lower", "eol_upper", "rul_mean",
                       "crossing_fraction")
PREDICTION_UNITS = ("s", "s", "s", "s", "s", "1")
TRAJECTORY_CHANNELS = ("t_p", "mean", "lower", "upper")
TRAJECTORY_UNITS = ("s", "degC", "degC", "degC")


@dataclass(frozen=True)
class Schedule:
    """When predictions are due and whether a busy worker skips one."""
    interval: float = 30.0  # s of stand time between predictions
    keep_all: bool = True  # lockstep: queue every prediction; real time: skip when busy


class OnlinePrognosis:
    """Health feature in from the DAQ blocks, predictions out on a worker thread."""

    def __init__(self, feature: str, config: PrognosisConfig | None = None,
                 schedule: Schedule | None = None, recorder=None, show=None) -> None:
        self.feature = feature  # channel of the daq_low stream (the housing thermocouple)
        self.prognoser = GPPrognoser(config)
        self.schedule = schedule or Schedule()
        self.recorder = recorder
        self.show = show
        self.predictions: list[Prediction] = []
        self.skipped = 0
        self.failed = 0
        self._worker = ThreadPoolExecutor(1, thread_name_prefix="prognoser")
        self._pending: list[Future] = []
        self._next: float | None = None
        self.t = 0.0

    def confirm(self, fault: str, t: float) -> None:
        """Arm the prognoser with a confirmed ``fault`` at time ``t``."""
        if self.prognoser.fault is None:
            self.prognoser.confirm_fault(fault)
            if self.prognoser.fault is not None and self.recorder is not None:
                self.recorder.event(t, "prognosis.armed", f"prognosis armed by {fault}")

    def __call__(self, block: SampleBlock) -> None:
        """Take a block: add the health feature, collect finished predictions, submit due ones."""
        if block.stream != Stream.DAQ_LOW or self.feature not in block.channels:
            return
        y = block.column(self.feature)
        t = block.times()
        # one point per block (a block mean): the GP fits the trend, not the 1 kHz noise
        if not np.isfinite(y).any():
            return
        self.prognoser.add(np.array([t.mean()]), np.array([np.nanmean(y)]))
        self.t = float(t[-1])
        self._collect()
        if not self.prognoser.triggered:
            return
        if self._next is None:
            self._next = self.prognoser.onset_time + self.schedule.interval
        while self.t >= self._next:
            t_p = self._next
            self._next += self.schedule.interval
            if not self.schedule.keep_all and any(not f.done() for f in self._pending):
                self.skipped += 1
                continue
            # the worker gets its own copy of the history: the loop never waits on a lock
            self._pending.append(self._worker.submit(self.prognoser.predict, t_p,
                                                     self.prognoser.history()))

    def _collect(self) -> None:
        # one look at each future: one that finishes between two looks would otherwise be
        # in neither list, a prediction lost
        done, still = [], []
        for f in self._pending:
            (done if f.done() else still).append(f)
        self._pending = still
        for f in done:
            try:
                p = f.result()
            except Exception as exc:  # a failed fit costs one prediction, never the run
                self.failed += 1
                if self.recorder is not None:
                    self.recorder.event(self.t, "prognosis.error",
                                        f"prediction failed: {type(exc).__name__}: {exc}")
                continue
            if p is not None:
                self._publish(p)

    def _publish(self, p: Prediction) -> None:
        self.predictions.append(p)
        lo, hi = p.eol_bounds
        if self.recorder is not None:
            self.recorder.add(self.prediction_block(p))
            self.recorder.add(SampleBlock(
                "prognosis_trajectory", float(p.grid[0]), None, TRAJECTORY_CHANNELS,
                TRAJECTORY_UNITS, np.column_stack([np.full(p.grid.size, p.t_p), p.mean,
                                                   p.band[0], p.band[1]]), p.grid))
            self.recorder.event(p.t_p, "prognosis.prediction",
                                f"EOL {p.eol_mean / 60:.2f} min (90 %: {lo / 60:.2f}–"
                                f"{hi / 60:.2f}), RUL {p.rul_mean / 60:.2f} min")
        if self.show is not None:
            self.show(p)

    @staticmethod
    def prediction_block(p: Prediction) -> SampleBlock:
        """A prediction as a one-row SampleBlock for the recording."""
        lo, hi = p.eol_bounds
        row = [p.t_p, p.eol_mean, lo, hi, p.rul_mean, p.crossing_fraction]
        return SampleBlock("prognosis", p.t_p, None, PREDICTION_CHANNELS, PREDICTION_UNITS,
                           np.array([row]), np.array([p.t_p]))

    def finish(self) -> list[Prediction]:
        """Wait for the queued predictions (after the run: the loop is no longer waiting)."""
        for f in list(self._pending):
            f.exception()  # wait; _collect reports a failure
        self._collect()
        self._worker.shutdown(wait=True)
        self.predictions.sort(key=lambda p: p.t_p)
        return self.predictions
