"""What the live view shows, made from the run's own blocks and events.

Rows at 10 Hz of stand time, the diagnoser's state and the prognoser's predictions.

The same model runs in the bridge (fed as the loop records) and in ``hil view`` (fed from a
recording's blocks in time order), so a recording is shown as its run was. It takes only
the last sample of each block — the view is a decimated copy, never an analysis — and
emits a row when the 1 kHz card's stream passes the next row time, with the latest value
of every signal. A 20 kHz stretch that the recording does not hold (a policy recording
between snapshots) shows as a gap, never as the last value carried on.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from drivers.streams import SampleBlock, Stream
from hil.scenario.stand import StandConfig

#: rows per second of stand time
ROW_RATE = 10.0
#: a vibration value older than this (s) is not shown: its stream has a gap there
STALE = 0.25
TEMPERATURES = ("tc_nut_nominal", "tc_housing_nominal", "tc_nut_faulty", "tc_housing_faulty")
ROW_FIELDS = ("t", "position_nominal", "position_faulty", "position_setpoint",
              "current_nominal", "current_faulty", "current_load", "current_combined",
              "load", "load_setpoint", *TEMPERATURES, "vibration_nominal", "vibration_faulty")
PREDICTION_FIELDS = ("t_p", "eol_mean", "eol_lower", "eol_upper", "rul_mean")


@dataclass(frozen=True)
class ViewConfig:
    """The stand's figures the view needs to put signals in engineering units."""

    axes: dict[str, str]  # role → Galil axis letter
    actuator: str  # the watched (driven) actuator
    counts_per_metre: float
    amps_per_volt: float
    load_cell_volts_per_newton: float
    current_limit: float
    temperature_abort: float
    failure_temperature: float | None = None
    title: str = ""

    @classmethod
    def of(cls, stand: StandConfig, actuator: str, safety, title: str = "") -> ViewConfig:
        """The view's configuration from the stand file, the watched actuator and the limits."""
        axes = stand.axes
        return cls(axes={"nominal": axes.nominal, "faulty": axes.faulty, "load": axes.load},
                   actuator=actuator, counts_per_metre=stand.scales.counts_per_metre,
                   amps_per_volt=stand.galil.amplifier_amps_per_volt,
                   load_cell_volts_per_newton=stand.scales.load_cell_volts_per_newton,
                   current_limit=float(safety.current_limit),
                   temperature_abort=float(safety.temperature_abort),
                   failure_temperature=85.0 if getattr(safety, "failure_is_end", False)
                   else None, title=title)

    def as_dict(self) -> dict:
        """The configuration as a plain dict (for the view's process)."""
        return {"axes": self.axes, "actuator": self.actuator,
                "counts_per_metre": self.counts_per_metre, "amps_per_volt": self.amps_per_volt,
                "load_cell_volts_per_newton": self.load_cell_volts_per_newton,
                "current_limit": self.current_limit,
                "temperature_abort": self.temperature_abort,
                "failure_temperature": self.failure_temperature, "title": self.title}


@dataclass
class Diagnosis:
    """The diagnoser as the view shows it: detection, the ambiguity set, the last symbols."""

    detected_at: float | None = None
    candidates: list[str] = field(default_factory=list)
    symbols: list[str] = field(default_factory=list)
    result: str = ""
    vibration_feature: str = ""


@dataclass
class Supervisor:
    state: str = "running"  # running, tripped, ended
    reason: str = ""
    degraded: str = ""


class ViewModel:
    """Blocks and events in, rows, events, predictions and states out (see :meth:`take`)."""

    def __init__(self, config: ViewConfig | None = None) -> None:
        self.config = config  # None: events only (the panels of a recording at a time)
        self._latest: dict[str, float] = dict.fromkeys(ROW_FIELDS, math.nan)
        self._vibration_t = {"nominal": -math.inf, "faulty": -math.inf}
        self._next_row: float | None = None
        self.rows: list[dict] = []
        self.events: list[tuple[float, str, str]] = []
        self.predictions: list[dict] = []
        self.diagnosis = Diagnosis()
        self.supervisor = Supervisor()
        self.t = 0.0

    # -- blocks ------------------------------------------------------------------------

    def add(self, block: SampleBlock) -> None:
        """A block in time order; a 1 kHz card's block emits the rows it passes."""
        if block.n_samples == 0:
            return
        self.update(block)
        if block.stream == Stream.DAQ_LOW:
            self._rows_to(block.t_last)

    def rows_at(self, t: float, latest: dict[str, SampleBlock]) -> None:
        """The rows up to ``t`` from each stream's newest block.

        What the bridge's tap keeps instead of every block: the same rows, for a fraction of the
        work.
        """
        for block in latest.values():
            if block.n_samples:
                self.update(block)
        self._rows_to(t)

    def update(self, block: SampleBlock) -> None:
        """The newest values a block brings (no row is emitted)."""
        taker = {Stream.DATA_RECORD: self._from_record, Stream.SETPOINTS: self._from_setpoints,
                 Stream.DAQ_HIGH: self._from_high, Stream.DAQ_LOW: self._from_low,
                 "prognosis": self._from_prognosis}.get(block.stream)
        if taker is not None:
            taker(block)

    def _from_record(self, block: SampleBlock) -> None:
        """Positions and motor currents from the controller's data record.

        And their sum, the supply's load.
        """
        last, ch, v, c = block.data[-1], block.channels, self._latest, self.config
        for role in ("nominal", "faulty"):
            name = f"{c.axes[role]}.motor_position"
            if name in ch:
                v[f"position_{role}"] = last[ch.index(name)] / c.counts_per_metre * 1e3
        total = 0.0
        for role in ("nominal", "faulty", "load"):
            name = f"{c.axes[role]}.analog_in"
            if name in ch:
                amps = float(last[ch.index(name)]) * c.amps_per_volt
                v[f"current_{role}"] = amps
                total += abs(amps)
        v["current_combined"] = total

    def _from_setpoints(self, block: SampleBlock) -> None:
        last, ch = block.data[-1], block.channels
        self._latest["position_setpoint"] = float(last[ch.index("position_setpoint")]) * 1e3
        self._latest["load_setpoint"] = float(last[ch.index("force_setpoint")])

    def _from_high(self, block: SampleBlock) -> None:
        """Vibration energy: the RMS of the block's accelerometer samples."""
        ch = block.channels
        for role in ("nominal", "faulty"):
            name = f"accel_{role}"
            if name in ch:
                col = block.data[:, ch.index(name)]
                self._latest[f"vibration_{role}"] = float(np.sqrt(np.nanmean(col * col)))
                self._vibration_t[role] = block.t_last

    def _from_low(self, block: SampleBlock) -> None:
        last, ch = block.data[-1], block.channels
        if "load_cell" in ch:
            self._latest["load"] = float(last[ch.index("load_cell")]) / (
                self.config.load_cell_volts_per_newton)
        for name in TEMPERATURES:
            if name in ch:
                self._latest[name] = float(last[ch.index(name)])

    def _from_prognosis(self, block: SampleBlock) -> None:
        for row in block.data:
            self.predictions.append(dict(zip(PREDICTION_FIELDS, map(float, row[:5]),
                                             strict=True)))

    def _rows_to(self, t: float) -> None:
        if self._next_row is None:
            self._next_row = math.floor(t * ROW_RATE) / ROW_RATE
        while self._next_row <= t + 1e-9:
            row = dict(self._latest)
            row["t"] = self._next_row
            for role, seen in self._vibration_t.items():
                if self._next_row - seen > STALE:
                    row[f"vibration_{role}"] = math.nan
            self.rows.append(row)
            self._next_row += 1.0 / ROW_RATE
        self.t = t

    # -- events ------------------------------------------------------------------------

    def event(self, t: float, kind: str, text: str) -> None:
        """Take an event: the diagnosis panel follows the diagnoser's events."""
        self.events.append((t, kind, text))
        d = self.diagnosis
        if kind.startswith("diagnosis.model1."):
            what = kind.rsplit(".", 1)[-1]
            if what == "detection":
                d.detected_at = t
                d.candidates = ["every fault of the table"]
                d.symbols.append(text.removeprefix("fault detected: "))
            elif what == "symbol":
                d.symbols.append(text)
            elif what == "ambiguity":
                d.candidates = [c.strip() for c in text.removeprefix("candidates:").split(",")
                                if c.strip()]
            elif what == "feature" and text.startswith("vibration_energy"):
                d.vibration_feature = text
            elif what == "diagnosis":
                d.result = text
            d.symbols = d.symbols[-6:]
        elif kind.startswith("safety."):
            self.supervisor.state = "tripped"
            self.supervisor.reason = f"{kind.removeprefix('safety.')}: {text}"
        elif kind == "run.degraded":
            self.supervisor.degraded = text
        elif kind == "run.end":
            if self.supervisor.state == "running":
                self.supervisor.state = "ended"
            self.supervisor.reason = self.supervisor.reason or text

    @classmethod
    def state_at(cls, events: list[tuple[float, str, str]], t: float) -> dict:
        """The panels as they stood at stand time ``t`` of a recording."""
        model = cls()
        for e in events:
            if e[0] <= t:
                model.event(*e)
        model.t = t
        return model.state()

    def state(self) -> dict:
        """What the text panels show, now."""
        d, s = self.diagnosis, self.supervisor
        return {"t": self.t, "detected_at": d.detected_at, "candidates": list(d.candidates),
                "symbols": list(d.symbols), "result": d.result,
                "vibration_feature": d.vibration_feature, "supervisor": s.state,
                "reason": s.reason, "degraded": s.degraded}


__all__ = ["PREDICTION_FIELDS", "ROW_FIELDS", "ViewConfig", "ViewModel"]
