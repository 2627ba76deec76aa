"""The FLEA stand in software: three actuators, the coupling, faults and every sensor.

:class:`Stand` implements the Galil emulator's :class:`~emulators.galil.plant.AxisPlant`
(axis A = nominal test actuator, B = faulty test actuator, C = load actuator), so the
controller's servo drives it exactly as it drives the built-in plant. Motor currents reach
the host through the Galil's analog inputs 1–3 (1 V/A current monitors). The DAQ cards read
the other sensors (load cell, nut accelerometers, thermocouples) through :meth:`sample`,
which interpolates the per-servo-sample history at their own sample clocks.
"""

from __future__ import annotations

import numpy as np

from .actuator import TWO_PI, Actuator
from .faults import FaultSchedule
from .parameters import StandParameters, load_parameters

HISTORY = 1 << 15  # servo samples kept for the DAQ cards (32 s at TM 1000)
#: Current monitors on the Galil analog inputs: volts per ampere.
CURRENT_MONITOR = 1.0
ROLES = ("nominal", "faulty", "load")

_TRACKS = ("t", "force", "speed_nominal", "speed_faulty", "phase_nominal", "phase_faulty",
           "tc_nut_nominal", "tc_housing_nominal", "tc_nut_faulty", "tc_housing_faulty",
           "spall_nominal", "spall_faulty")
_COLUMN = {name: k for k, name in enumerate(_TRACKS)}


class Stand:
    """Physics of the whole stand, stepped once per Galil servo sample."""

    n_axes = 3

    def __init__(self, params: StandParameters | None = None,
                 faults: FaultSchedule | None = None, seed: int = 0,
                 jam: dict | None = None) -> None:
        self.params = params or load_parameters(seed=seed)
        p = self.params
        self.faults = faults or FaultSchedule.empty()
        self.rng = np.random.default_rng(seed + 1_000_003)
        self.actuators = [Actuator(a, p.ambient_temperature, p.bus_voltage)
                          for a in (p.nominal, p.faulty, p.load)]
        self.nominal, self.faulty, self.load = self.actuators
        if jam is None:
            from .parameters import load_jam

            jam = load_jam()
        self.jam = jam
        self.t = 0.0
        self.outputs = 0
        self.coupled: int | None = None  # index of the coupled test actuator
        self._engaged = (0.0, 0.0)
        self.force = 0.0
        self._jams = [self.faults.on("jam", r) for r in ROLES]
        self._spalls = [self.faults.on("spall", r) for r in ROLES]
        self._motor = [self.faults.on("motor_failure", r) for r in ROLES]
        self._sensor_faults = {f.sensor: [] for f in self.faults.sensor}
        for f in self.faults.sensor:
            self._sensor_faults[f.sensor].append(f)
        self._phase = [0.0, 0.0]
        self._per_turn = self.params.vibration.balls_per_turn / TWO_PI
        self._mechanical = any(self._jams) or any(self._spalls) or any(self._motor)
        # The current monitors' noise, drawn a few thousand at a time from a generator of
        # its own: one scalar draw per reading was a tenth of the servo sample's cost.
        self._current_rng = np.random.default_rng(seed + 2_000_003)
        self._current_noise: list[float] = []
        self._current_i = 0
        self._current_names = tuple(f"current_{r}" for r in ROLES)
        self._any_spall = any(self._spalls)
        self._encoder_faults = any(f.sensor.startswith("encoder_") for f in self.faults.sensor)
        # One tuple per servo sample in a ring of Python objects: cheaper per sample than
        # writing numpy scalars; the DAQ converts only the window it samples.
        self._history: list[tuple] = [()] * HISTORY
        self.ticks = 0
        self._record()

    # -- the axis interface (called by the Galil servo loop) --------------------------------

    def set_outputs(self, bits: int) -> None:
        c = self.params.coupling
        self.outputs = bits
        if bits & (1 << (c.nominal_output - 1)):
            target = 0
        elif bits & (1 << (c.faulty_output - 1)):
            target = 1
        else:
            target = None
        if target != self.coupled:
            self.coupled = target
            if target is not None:  # the electromagnet engages at zero force
                self._engaged = (self.actuators[target].position, self.load.position)
            self.force = 0.0

    def step(self, volts: list[float], dt: float) -> None:
        t = self.t
        force = 0.0
        k = self.coupled
        nom, fau, load = self.actuators
        if k is not None:
            test = self.actuators[k]
            c = self.params.coupling
            x0, y0 = self._engaged
            force = c.stiffness * ((test.position - x0) + (load.position - y0)) + (
                c.damping * (test.velocity + load.velocity)
            )
        self.force = force
        if self._mechanical:
            self._mechanical_faults(t, force, k)
        nom.step(volts[0], force if k == 0 else 0.0, dt)
        fau.step(volts[1], force if k == 1 else 0.0, dt)
        load.step(volts[2], 0.0 if k is None else force, dt)
        phase = self._phase
        phase[0] += self._per_turn * abs(nom.speed) * dt
        phase[1] += self._per_turn * abs(fau.speed) * dt
        self.t = t + dt
        self.ticks += 1
        self._record()

    def _mechanical_faults(self, t: float, force: float, k: int | None) -> None:
        """Jam friction, spall drag and dead motors at time ``t`` (before the step)."""
        jam = self.jam
        for n, act in enumerate(self.actuators):
            on = force if (n == 2 or n == k) and k is not None else 0.0
            if self._motor[n] and not act.motor_failed:
                act.motor_failed = any(f.level(t) > 0 for f in self._motor[n])
            if self._jams[n]:
                level = sum(f.level(t) for f in self._jams[n])
                press = abs(on) * (1.0 + jam["asymmetry"] * (1 if on > 0 else -1 if on < 0 else 0))
                act.jam_force = level * jam["friction"] * (jam["preload"] + press)
            if self._spalls[n]:
                level = sum(f.level(t) for f in self._spalls[n])
                drag = self.params.vibration.spall_friction * level
                act.jam_force = (act.jam_force if self._jams[n] else 0.0) + drag

    def _record(self) -> None:
        nom, fau = self.nominal, self.faulty
        t = self.t
        if self._any_spall:
            spall_n = sum(f.level(t) for f in self._spalls[0])
            spall_f = sum(f.level(t) for f in self._spalls[1])
        else:
            spall_n = spall_f = 0.0
        self._history[self.ticks % HISTORY] = (
            t, self.force, nom.speed, fau.speed, self._phase[0], self._phase[1],
            nom.t_nut, nom.t_housing, fau.t_nut, fau.t_housing, spall_n, spall_f,
        )

    def _window(self, first_tick: int, last_tick: int) -> np.ndarray:
        """History rows of ticks ``first_tick..last_tick`` as a (rows, tracks) array."""
        ring = self._history
        a, b = first_tick % HISTORY, last_tick % HISTORY
        rows = ring[a : b + 1] if a <= b else ring[a:] + ring[: b + 1]  # slices, no index loop
        return np.array(rows)

    def _faulted(self, name: str, value: float) -> float:
        for f in self._sensor_faults.get(name, ()):
            value = f.apply(self.t, value)
        return value

    def encoder(self, axis: int) -> int:
        """The encoder reading the host sees (with any position-sensor fault)."""
        raw = self.actuators[axis].encoder()
        name = f"encoder_{ROLES[axis]}"
        return round(self._faulted(name, raw)) if name in self._sensor_faults else raw

    @property
    def position_sensor_faults(self) -> bool:
        return self._encoder_faults

    def position_sensor_error(self, axis: int) -> int:
        """Counts between the reading the host sees and the true encoder.

        Sensor faults are injected in software between the sensor and the acquisition, as
        on the FLEA stand: the Galil's servo keeps closing on the true encoder, so a stuck
        position reading is a wrong number in the data, not a runaway axis.
        """
        return self.encoder(axis) - self.actuators[axis].encoder()

    def sense(self, axis: int) -> tuple[int, int, bool, bool, bool]:
        act = self.actuators[axis]
        raw = act.encoder()
        x = act.position
        half = act.p.stroke / 2
        return raw, raw, x >= half, x <= -half, x < 0.0

    def aux_encoder(self, axis: int) -> int:
        return self.actuators[axis].encoder()

    def limit_switches(self, axis: int) -> tuple[bool, bool]:
        act = self.actuators[axis]
        half = act.p.stroke / 2
        return act.position >= half, act.position <= -half

    def home_switch(self, axis: int) -> bool:
        return self.actuators[axis].position < 0.0

    def analog_input(self, channel: int) -> float:
        if 1 <= channel <= 3:
            i = self._current_i
            if i >= len(self._current_noise):
                self._current_noise = (self.params.noise.current
                                       * self._current_rng.standard_normal(4096)).tolist()
                i = 0
            self._current_i = i + 1
            amps = self.actuators[channel - 1].current + self._current_noise[i]
            name = self._current_names[channel - 1]
            if name in self._sensor_faults:
                amps = self._faulted(name, amps)
            return max(-10.0, min(10.0, amps * CURRENT_MONITOR))
        return 0.0

    def digital_inputs(self) -> int:
        return 0xFF

    # -- sensors for the DAQ cards ------------------------------------------------------------

    def sample(self, sensor: str, times: np.ndarray, noise: bool = True) -> np.ndarray:
        """Sensor readings in physical units (N, g, °C) at ``times``, within recent history.

        Times must lie between the oldest kept servo sample and the stand's present.
        ``noise=False`` gives the noise-free reading (what tests compare the DAQ against).
        """
        return self.sample_many((sensor,), times, noise)[0]

    def sample_many(self, sensors: tuple[str, ...] | list[str], times: np.ndarray,
                    noise: bool = True) -> list[np.ndarray]:
        """:meth:`sample` for several sensors at the same ``times`` (one card scan).

        The history window is built once for all of them: a card samples all its channels at
        every scan, and building the window was most of the cost of sampling one sensor.
        """
        if times.size == 0:
            return [np.zeros(0) for _ in sensors]
        lo = max(0, self.ticks - HISTORY + 1)
        t_first = self._history[lo % HISTORY][0]
        dt = (self.t - t_first) / max(self.ticks - lo, 1)
        k_a = max(lo, int((times[0] - t_first) / dt) + lo - 2)
        k_b = min(self.ticks, int((times[-1] - t_first) / dt) + lo + 2)
        window = self._window(k_a, k_b)
        ts = window[:, 0]

        def h(track: str) -> np.ndarray:
            return window[:, _COLUMN[track]]

        sigma = self.params.noise
        out = []
        for sensor in sensors:
            if sensor == "load_cell":
                values = np.interp(times, ts, h("force"))
                if noise:
                    values += sigma.load_cell * self.rng.standard_normal(times.size)
            elif sensor.startswith("tc_"):
                values = np.interp(times, ts, h(sensor))
                if noise:
                    values += sigma.thermocouple * self.rng.standard_normal(times.size)
            elif sensor.startswith("accel_"):
                values = self._vibration(sensor[len("accel_"):], times, ts, h, noise)
            else:
                raise KeyError(f"no DAQ sensor {sensor!r}")
            for f in self._sensor_faults.get(sensor, ()):
                values = f.apply_block(times, values)
            out.append(values)
        return out

    def _vibration(self, role: str, times, ts, h, noise: bool = True) -> np.ndarray:
        v = self.params.vibration
        speed = np.interp(times, ts, h(f"speed_{role}"))
        phase = np.interp(times, ts, h(f"phase_{role}"))
        revs = np.abs(speed) / TWO_PI
        force = np.interp(times, ts, h("force"))
        coupled = self.coupled == ROLES.index(role)
        load_factor = np.sqrt(1.0 + np.abs(force) / 100.0) if coupled else 1.0
        amplitude = v.gain * revs * load_factor
        angle = TWO_PI * phase
        signal = amplitude * (np.sin(angle) + 0.3 * np.sin(2 * angle + 0.7))
        spall = np.interp(times, ts, h(f"spall_{role}"))
        if spall.any():
            pass_rate = np.maximum(v.balls_per_turn * revs, 1e-3)
            since = (phase - np.floor(phase)) / pass_rate  # s since the last ball pass
            burst = np.exp(-since / v.spall_decay) * np.sin(TWO_PI * v.resonance * since)
            signal = signal + spall * v.spall_impulse * burst * np.minimum(revs / 5.0, 1.0)
        if noise:
            signal = signal + v.noise * self.rng.standard_normal(times.size)
        return signal

    # -- what the tests and the bridge read directly ---------------------------------------

    def temperatures(self, role: str) -> tuple[float, float, float]:
        act = self.actuators[ROLES.index(role)]
        return act.t_winding, act.t_housing, act.t_nut

    @property
    def motor_failed(self) -> bool:
        return any(a.motor_failed for a in self.actuators)

    def describe(self) -> dict[str, float]:
        return {"t": self.t, "force": self.force,
                **{f"{r}_current": a.current for r, a in zip(ROLES, self.actuators, strict=True)}}


def flea_stand(seed: int = 0, faults: FaultSchedule | None = None) -> Stand:
    """The shipped FLEA stand with articles drawn by ``seed``."""
    return Stand(load_parameters(seed=seed), faults, seed=seed)


__all__ = ["Stand", "flea_stand"]
