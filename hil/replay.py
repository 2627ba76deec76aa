"""Flight replay: a logged (or live) flight drives the stand through the aircraft adapter.

``hil replay FLIGHT.tlog|.bin`` reads the log on vehicle time, maps every state sample to a
test-actuator position and an ERITS-based load, holds them at the stand's control rate and
runs them like any scenario — recorded and reported like ``hil run``, with the aircraft state
and the adapter's output (ERITS, regime) beside the stand's streams. The temperature abort
defaults to 60 °C, as in the paper's flight experiments.
"""

from __future__ import annotations

import time
from pathlib import Path

from drivers.mavlink import AircraftLog, read_log

from .aircraft import AircraftAdapter, FlightProfile, ServoCalibration, load_config
from .config import SafetyLimits, Scenario, embedded_stand


def flight_scenario(log: AircraftLog, name: str, control_rate: float = 100.0,
                    seed: int = 0) -> tuple[Scenario, list]:
    """A scenario playing ``log``; also returns the blocks to record beside the stand's."""
    if log.state is None:
        raise ValueError(f"{log.report.source}: no servo outputs in the log, nothing to replay")
    adapter = AircraftAdapter(load_config(), log.params)
    setpoints = adapter.setpoints(log.state, control_rate)
    sc = Scenario(name=name, seed=seed, actuator="faulty", profile=FlightProfile(setpoints),
                  safety=SafetyLimits(temperature_abort=60.0), control_rate=control_rate,
                  stand=embedded_stand(), source=log.report.source)
    return sc, [log.state, setpoints]


def replay_scenario(path: str | Path, control_rate: float = 100.0) -> tuple[Scenario, list, dict]:
    log = read_log(path)
    sc, extra = flight_scenario(log, f"replay-{Path(path).stem}", control_rate)
    return sc, extra, log.report.as_dict()


class LiveFlightProfile:
    """Stand setpoints from a live link: the newest state sample, mapped when asked."""

    shape = "live flight"
    #: a flight has no duty cycle for the prognoser's covariance to repeat
    duty_period: float | None = None
    #: stand seconds a run waits for the first message, and the silence that ends a flight
    FIRST_MESSAGE = 10.0
    SILENCE = 2.0

    def __init__(self, source, adapter: AircraftAdapter, duration: float) -> None:
        self.source = source
        self.adapter = adapter
        self.duration = duration
        self._last = (0.0, 0.0)
        self._params_seen = 0
        self._x = 0.0  # the slewed position (the stand starts at mid-stroke)
        self._t_last: float | None = None

    def fault(self, t: float) -> str | None:
        """Why the aircraft can no longer give setpoints (None while it can): holding the
        last one and calling the run complete would fly a stand nobody is steering."""
        silent = time.monotonic() - self.source.last_receive
        if not self.source.report.messages:
            if t > self.FIRST_MESSAGE:
                return f"no MAVLink message in the first {t:.0f} s of the run"
            return None
        if silent > self.SILENCE:
            return f"the aircraft link has been silent for {silent:.1f} s"
        return None

    def _now(self) -> tuple[float, float]:
        self._calibrate()
        state = self.source.latest()
        if state is not None:
            mapped = self.adapter.map_sample(state["t"], state)
            self._last = (mapped[0], mapped[1])
        return self._last  # the last good setpoint is held while nothing new arrives

    def _calibrate(self) -> None:
        """The vehicle's SERVOn_MIN/TRIM/MAX/REVERSED, as they arrive on the link: the same
        calibration a replay of the same bytes takes from the log."""
        with self.source.lock:
            if len(self.source.builder.params) == self._params_seen:
                return
            params = dict(self.source.builder.params)
        self._params_seen = len(params)
        channel = self.adapter.cfg["stand"]["servo_channel"]
        self.adapter.servo = ServoCalibration.from_params(params, channel)

    def position(self, t: float) -> float:
        """The servo's position, slewed as a replay's is: the actuator cannot step."""
        target = self._now()[0]
        dt = max(0.0, t - self._t_last) if self._t_last is not None else 0.0
        step = self.adapter.cfg["stand"]["max_speed"] * (dt if dt > 0 else 0.01)
        self._x = self._x + max(-step, min(step, target - self._x))
        self._t_last = t
        return self._x

    def force(self, t: float) -> float:
        return self._now()[1]

    def moving(self, t: float) -> bool:
        return True


def live_scenario(connection: str, tlog: Path, duration: float,
                  control_rate: float = 100.0):
    """A real-time scenario flying a live link; returns it and the live source."""
    from drivers.mavlink.live import LiveSource

    source = LiveSource(connection, tlog=tlog)
    adapter = AircraftAdapter(load_config(), {})
    sc = Scenario(name="fly", actuator="faulty",
                  profile=LiveFlightProfile(source, adapter, duration),
                  safety=SafetyLimits(temperature_abort=60.0), control_rate=control_rate,
                  stand=embedded_stand(), source=connection)
    return sc, source
