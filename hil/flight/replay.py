"""Flight replay: a logged (or live) flight drives the stand through the aircraft adapter.

``hil replay FLIGHT.tlog|.bin`` reads the log on vehicle time, maps every state sample to a
test-actuator position and an ERITS-based load, holds them at the stand's control rate and
runs them like any scenario — recorded and reported like ``hil run``, with the aircraft state
and the adapter's output (ERITS, regime) beside the stand's streams. The temperature abort
defaults to 60 °C, as in the paper's flight experiments.
"""

from __future__ import annotations

import bisect
import math
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from drivers.mavlink import AircraftLog, read_log
from hil.flight.aircraft import (
    BOUND_EVENTS,
    REGIMES,
    AircraftAdapter,
    FlightProfile,
    ServoCalibration,
    load_config,
)
from hil.scenario.config import SafetyLimits, Scenario, default_stand, load_injections
from hil.stand.session import Inputs


def flight_scenario(log: AircraftLog, name: str, control_rate: float = 100.0,
                    seed: int = 0, injections: str | None = None) -> tuple[Scenario, Inputs]:
    """A scenario playing ``log``, and what its recording and results take from it.

    ``injections`` names an injection file (:func:`hil.scenario.config.load_injections`): the
    faults, load switches and limits the flight is flown with.
    """
    if log.state is None:
        raise ValueError(f"{log.report.source}: no servo outputs in the log, nothing to replay")
    cfg = load_config()
    channel = cfg["stand"]["servo_channel"]
    if log.report.servo_channels and channel not in log.report.servo_channels:
        raise ValueError(f"{log.report.source}: servo output {channel} (the test actuator's, "
                         f"aircraft.toml [stand] servo_channel) carries nothing; the log has "
                         f"{', '.join(map(str, log.report.servo_channels))}")
    adapter = AircraftAdapter(cfg, log.params)
    setpoints = adapter.setpoints(log.state, control_rate)
    sc = Scenario(name=name, seed=seed, actuator="faulty", profile=FlightProfile(setpoints),
                  safety=SafetyLimits(temperature_abort=60.0), control_rate=control_rate,
                  stand=default_stand(), source=log.report.source)
    if injections:
        inj = load_injections(injections, sc.profile.duration)
        sc.faults, sc.coupling, sc.safety, sc.seed = inj.faults, inj.coupling, inj.safety, inj.seed
        if inj.recording is not None:
            sc.stand = replace(sc.stand, recording=inj.recording)
        sc.source = f"{sc.source} with {inj.source}"
    report = read_report(log, setpoints, cfg)
    return sc, Inputs(blocks=[log.state, setpoints], properties={"flight_log": report},
                      events=bound_events(setpoints), results={"flight_log": report})


#: What the adapter assumes for an input a log does not have (the read report's warnings).
ASSUMED = {"airspeed": "no airspeed in the log: {missing_airspeed_kt:g} KIAS assumed throughout",
           "press_abs": "no static pressure in the log: density fixed at {fixed_density:g} "
                        "kg/m³",
           "nz": "no accelerometer in the log: 1 g assumed throughout (no pull-ups)",
           "servo calibration": "the vehicle never sent its servo calibration: SERVOn_MIN/"
                                "TRIM/MAX 1100/1500/1900 µs assumed"}


def read_report(log: AircraftLog, setpoints, cfg: dict) -> dict:
    """The read report of a flight.

    What was read, what was missing and assumed instead, and what the adapter made of it (ERITS
    range, time in each regime, bounds that acted).
    """
    report = log.report.as_dict()
    report["warnings"] = [ASSUMED[m].format(**cfg["mapping"]) for m in log.report.missing]
    if log.report.other_heartbeats:
        report["notes"] = [*report["notes"], f"{log.report.other_heartbeats} heartbeat(s) from "
                           "components other than the autopilot left out of the flight mode"]
    value = setpoints.column("erits")
    regime = setpoints.column("regime")
    flags = setpoints.column("flags").astype(np.int64)
    rate = setpoints.rate or 100.0
    report["erits_ft_s"] = [float(value.min()), float(value.max())]
    report["regimes_s"] = {r: float(np.sum(regime == k) / rate) for k, r in enumerate(REGIMES)}
    report["bounds_s"] = {text: float(np.sum((flags & bit) != 0) / rate)
                          for bit, text in BOUND_EVENTS.items() if np.any(flags & bit)}
    state_flags = log.state.column("flags").astype(np.int64)
    report["flagged_samples"] = int(np.count_nonzero(state_flags))
    return report


def report_lines(report: dict) -> list[str]:
    """The read report for the console: one summary line, then notes and warnings."""
    lines = [f"{report['source']}: {report['messages']} messages, {report['bad_data']} "
             f"BAD_DATA, {report['recovered_messages']} recovered; servo outputs "
             f"{', '.join(map(str, report['servo_channels'])) or 'none'}; ERITS "
             f"{report['erits_ft_s'][0]:.0f}–{report['erits_ft_s'][1]:.0f} ft/s; "
             + ", ".join(f"{r} {s:.1f} s" for r, s in report["regimes_s"].items())]
    lines += [f"  note: {n}" for n in report["notes"]]
    lines += [f"  warning: {w}" for w in report["warnings"]]
    lines += [f"  bound: {text} for {s:.1f} s" for text, s in report["bounds_s"].items()]
    return lines


def bound_events(setpoints) -> list[tuple[float, str, str]]:
    """One event wherever one of the adapter's bounds starts to act (``aircraft.bound``)."""
    flags = setpoints.column("flags").astype(np.int64)
    times = setpoints.times()
    events = []
    for bit, text in BOUND_EVENTS.items():
        on = (flags & bit) != 0
        starts = np.flatnonzero(on & ~np.concatenate([[False], on[:-1]]))
        events += [(float(times[i]), "aircraft.bound", text) for i in starts]
    return sorted(events)


#: ``synthetic[:SEED[:SECONDS]]``: the seeded synthetic flight instead of a log.
SYNTHETIC = "synthetic"


def read_flight(source: str | Path) -> tuple[AircraftLog, str]:
    """A flight log by path, or ``synthetic[:SEED[:SECONDS]]``; and its short name.

    The synthetic one is a seeded flight with manoeuvres, turbulence and pull-ups, written as a tlog
    and read like any other. The short name is for the recording.
    """
    text = str(source)
    if not text.startswith(SYNTHETIC) or Path(text).exists():
        return read_log(text), Path(text).stem
    parts = text.split(":")
    try:
        seed = int(parts[1]) if len(parts) > 1 else 0
        seconds = float(parts[2]) if len(parts) > 2 else 600.0
    except ValueError:
        raise ValueError(f"{text}: a synthetic flight is synthetic[:SEED[:SECONDS]]") from None
    if len(parts) > 3 or seed < 0 or not 1.0 <= seconds <= 24 * 3600:
        raise ValueError(f"{text}: a synthetic flight is synthetic[:SEED[:SECONDS]], "
                         "1 s to 24 h")
    import tempfile

    from drivers.mavlink.synthetic import make_flight

    with tempfile.TemporaryDirectory(prefix="hil-flight-") as folder:
        log = read_log(make_flight(Path(folder) / f"synthetic-{seed}.tlog", seconds, seed))
    log.report.source = text
    return log, f"synthetic-{seed}"


def replay_scenario(path: str | Path, control_rate: float = 100.0,
                    injections: str | None = None) -> tuple[Scenario, Inputs]:
    """A scenario replaying the flight log at ``path``, and what the run takes from it."""
    log, stem = read_flight(path)
    name = f"replay-{stem}" + (f"-{Path(injections).stem}" if injections else "")
    return flight_scenario(log, name, control_rate, injections=injections)


class LiveFlightProfile:
    """Stand setpoints from a live link, played as a replay of the same bytes would play them.

    The flight runs :attr:`LATENCY` behind the vehicle, on vehicle time: from the cycle the
    first state sample arrives, plus the latency, stand cycle k plays the state at vehicle
    time ``t0 + i / rate`` (i cycles into the flight), mapped, held, slewed and loaded
    exactly as :meth:`~hil.flight.aircraft.AircraftAdapter.setpoints` does for a file. Every sample
    is mapped once, in order (the regime classifier has memory), just before it is played,
    so the vehicle's SERVOn_* parameters, sent at the start, are in hand. A sample that
    arrives later than the latency is played late, not skipped; until the first one the
    stand holds mid-stroke and no load.
    """

    shape = "live flight"
    #: a flight has no duty cycle for the prognoser's covariance to repeat
    duty_period: float | None = None
    #: stand seconds a run waits for the first message, and the silence that ends a flight
    #: (``hil fly --quiet``)
    FIRST_MESSAGE = 10.0
    QUIET = 2.0
    CYCLE = 0.01  # s, the bridge's control cycle (a live flight runs at 100 Hz)
    LATENCY = 0.5  # s the stand plays behind the vehicle (the link's jitter fits in it)

    def __init__(self, source, adapter: AircraftAdapter, duration: float,
                 quiet: float | None = None) -> None:
        self.source = source
        self.adapter = adapter
        self.duration = duration
        self.quiet = self.QUIET if quiet is None else quiet
        self.rate = 1.0 / self.CYCLE
        self._params_seen = 0
        self._times: list[float] = []  # vehicle times of the mapped samples
        self._mapped: list[tuple[float, ...]] = []
        self._start: int | None = None  # the stand cycle the flight's first sample plays at
        self._t0 = 0.0  # vehicle time of the first sample
        self._cycle = -1
        self._setpoint = (0.0, 0.0)  # (position, force) of the current cycle
        self._x = 0.0  # the slewed position (the stand starts at mid-stroke)
        self._f = 0.0  # the slewed load setpoint (the stand starts unloaded)

    def fault(self, t: float) -> str | None:
        """Why the aircraft can no longer give setpoints (None while it can).

        Holding the last one and calling the run complete would fly a stand nobody is steering.
        """
        silent = time.monotonic() - self.source.last_receive
        if not self.source.report.messages:
            if t > self.FIRST_MESSAGE:
                return f"no MAVLink message in the first {t:.0f} s of the run"
            return None
        if silent > self.quiet:
            return (f"link quiet: nothing from the aircraft for {silent:.1f} s "
                    f"(limit {self.quiet:g} s)")
        return None

    def _calibrate(self, params: dict[str, float]) -> None:
        """The vehicle's SERVOn_MIN/TRIM/MAX/REVERSED as they have arrived on the link.

        The calibration a replay of the same bytes takes from the log.
        """
        if len(params) == self._params_seen:
            return
        self._params_seen = len(params)
        channel = self.adapter.cfg["stand"]["servo_channel"]
        self.adapter.servo = ServoCalibration.from_params(params, channel)

    def _map_up_to(self, target: float) -> None:
        """Map every arrived sample up to vehicle time ``target``.

        And the one after it, so the held one is known to be the last at or before it.
        """
        from drivers.mavlink import STATE_CHANNELS

        with self.source.lock:
            rows = self.source.builder.rows[len(self._mapped):]
            rows = rows[:next((n + 1 for n, (tv, _) in enumerate(rows) if tv > target),
                              len(rows))]
            params = dict(self.source.builder.params)
        self._calibrate(params)
        for tv, values in rows:
            state = dict(zip(STATE_CHANNELS, values, strict=True))
            self._times.append(tv)
            self._mapped.append(self.adapter.map_sample(tv, state))

    def _play(self, k: int) -> tuple[float, float]:
        if k == self._cycle:
            return self._setpoint
        self._cycle = k
        if self._start is None:
            with self.source.lock:
                first = self.source.builder.rows[0][0] if self.source.builder.rows else None
            if first is None:
                return self._setpoint  # nothing heard yet: at rest, unloaded
            self._t0 = first
            self._start = k + round(self.LATENCY * self.rate)
        i = k - self._start
        if i < 0:
            return self._setpoint
        target = self._t0 + i / self.rate
        self._map_up_to(target)
        n = max(0, min(len(self._times) - 1, bisect.bisect_right(self._times, target) - 1))
        mapped = self._mapped[n]
        stand = self.adapter.cfg["stand"]
        step = stand["max_speed"] / self.rate
        self._x = self._x + max(-step, min(step, mapped[0] - self._x))
        f_step = stand["force_slew"] / self.rate
        goal = self.adapter.force_at(i / self.rate, mapped[8], mapped[9])
        self._f = self._f + max(-f_step, min(f_step, goal - self._f))
        self._setpoint = (self._x, self._f)
        return self._setpoint

    def _k(self, t: float) -> int:
        return math.floor(t * self.rate + 1e-6)

    def position(self, t: float) -> float:
        """Setpoint position (m) at stand time ``t``."""
        return self._play(self._k(t))[0]

    def force(self, t: float) -> float:
        """Setpoint force (N) at stand time ``t``."""
        return self._play(self._k(t))[1]

    def moving(self, t: float) -> bool:
        """Always True: a flight never rests."""
        return True


def live_scenario(connection: str, tlog: Path, duration: float,
                  control_rate: float = 100.0, injections: str | None = None,
                  quiet: float | None = None):
    """A real-time scenario flying a live link; returns it and the live source."""
    from drivers.mavlink.live import LiveSource

    inj = load_injections(injections, duration) if injections else None
    cfg = load_config()
    source = LiveSource(connection, tlog=tlog, servo_channel=cfg["stand"]["servo_channel"])
    adapter = AircraftAdapter(cfg, {})
    sc = Scenario(name="fly", actuator="faulty",
                  profile=LiveFlightProfile(source, adapter, duration, quiet),
                  safety=SafetyLimits(temperature_abort=60.0), control_rate=control_rate,
                  stand=default_stand(), source=connection)
    if inj is not None:
        sc.faults, sc.coupling, sc.safety, sc.seed = inj.faults, inj.coupling, inj.safety, inj.seed
        if inj.recording is not None:
            sc.stand = replace(sc.stand, recording=inj.recording)
        sc.source = f"{connection} with {inj.source}"
    return sc, source
