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

from . import kernel, physics, sensing
from .actuator import TWO_PI, Actuator, initial_state
from .faults import FaultSchedule
from .interference import Pickup
from .parameters import EnvironmentParameters, StandParameters, load_parameters
from .physics import HISTORY, NO_COUPLING, TRACKS

#: Current monitors on the Galil analog inputs: volts per ampere.
CURRENT_MONITOR = 1.0
#: Hz, the rate the Galil samples its analog inputs at (its servo clock, TM 1000)
SERVO_RATE = 1024.0
ROLES = ("nominal", "faulty", "load")
#: Where the stand time and the tick count sit in its record, in 8-byte words.
_T, _TICKS = (physics.STAND_STATE.fields[f][1] // 8 for f in ("t", "ticks"))
assert all(physics.STAND_STATE.fields[f][1] % 8 == 0 for f in ("t", "ticks"))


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
        self._acts = np.zeros(3, physics.ACTUATOR_STATE)
        for record, a in zip(self._acts, (p.nominal, p.faulty, p.load), strict=True):
            initial_state(record, a, p.ambient_temperature, p.bus_voltage)
        self.actuators = [Actuator(a, self._acts[n])
                          for n, a in enumerate((p.nominal, p.faulty, p.load))]
        self.nominal, self.faulty, self.load = self.actuators
        if jam is None:
            from .parameters import load_jam

            jam = load_jam()
        self.jam = jam
        self._s = np.zeros(1, physics.STAND_STATE)
        s = self._state = self._s[0]
        # plain views of the record for the two fields read on every scan and record (a
        # structured field look-up costs ten times an array item)
        self._floats, self._ints = self._s.view(np.float64), self._s.view(np.int64)
        s["coupled"] = NO_COUPLING
        s["stiffness"], s["damping"] = p.coupling.stiffness, p.coupling.damping
        s["per_turn"] = p.vibration.balls_per_turn / TWO_PI
        s["jam_asymmetry"], s["jam_friction"] = jam["asymmetry"], jam["friction"]
        s["jam_preload"] = jam["preload"]
        # a table without the power law's constants has Coulomb's law (exponent 1)
        s["jam_reference"] = jam.get("reference", 100.0)
        s["jam_exponent"] = jam.get("exponent", 1.0)
        s["spall_friction"] = p.vibration.spall_friction
        self._set_environment(p.environment, seed)
        self.outputs = 0
        #: the component faults as the compiled physics reads them: kind, actuator, onset,
        #: magnitude, growth (schedule order, which is the order their levels add up in)
        self._faults = np.array(
            [(physics.COMPONENT_KINDS.index(f.kind), ROLES.index(f.actuator), f.onset,
              f.magnitude, f.growth) for f in self.faults.component],
            dtype=np.float64).reshape(-1, 5)
        self._sensor_faults = {f.sensor: [] for f in self.faults.sensor}
        for f in self.faults.sensor:
            self._sensor_faults[f.sensor].append(f)
        # The current monitors' noise, drawn a few thousand at a time from a generator of
        # its own: one scalar draw per reading was a tenth of the servo sample's cost.
        self._current_rng = np.random.default_rng(seed + 2_000_003)
        self._current_noise = np.zeros(0)
        self._current_i = 0
        self._current_names = tuple(f"current_{r}" for r in ROLES)
        #: the interference on the cable to the Galil's analog inputs (the current monitors)
        self._monitor_pickup = Pickup(p.environment, np.random.default_rng(seed + 5_000_011))
        self._encoder_faults = any(f.sensor.startswith("encoder_") for f in self.faults.sensor)
        #: one row per servo sample (:data:`~.physics.TRACKS`), for the DAQ cards
        self._history = np.zeros((HISTORY, len(TRACKS)))
        #: (sensors, coupled actuator) → what the readings kernel needs to know of them
        self._plans: dict[tuple, tuple[np.ndarray, ...]] = {}
        v = p.vibration
        self._vibration = np.array([v.gain, v.balls_per_turn, v.spall_impulse, v.spall_decay,
                                    v.resonance, v.noise, v.jam_half, v.skid_energy])
        physics.record_history(self._acts, s, self._faults, self._history)

    def _set_environment(self, env: EnvironmentParameters, seed: int) -> None:
        """The environment's figures into the compiled state.

        The tones' phases are drawn by the seed from a generator of their own (a clean stand draws
        nothing: its readings stay those of the same seed without an environment).
        """
        s = self._state
        s["ambient0"] = self.params.ambient_temperature
        s["ambient_swing"] = env.ambient_swing
        s["ambient_omega"] = TWO_PI / env.ambient_period if env.ambient_period else 0.0
        s["backlash_half"] = 0.5 * env.backlash
        self._tones = np.zeros((0, 3))
        if env.clean:
            return
        rng = np.random.default_rng(seed + 3_000_003)
        if len(env.load_disturbance_hz) > 3:
            raise ValueError("the load path carries up to three disturbance tones")
        hz = (*env.load_disturbance_hz, 0.0, 0.0, 0.0)[:3]
        s["disturbance"] = env.load_disturbance
        for n, f in enumerate(hz):
            s[f"disturbance_w{n}"] = TWO_PI * f
            s[f"disturbance_p{n}"] = rng.uniform(0.0, TWO_PI)
        #: the structure's tones at the accelerometers: ω, amplitude (g), phase
        self._tones = np.array([(TWO_PI * f, env.structure_tone, rng.uniform(0.0, TWO_PI))
                                for f in env.structure_tone_hz]).reshape(-1, 3)

    # -- the stand's state ---------------------------------------------------------------------

    @property
    def t(self) -> float:
        """Stand time, s."""
        return self._floats.item(_T)

    @property
    def ticks(self) -> int:
        """Servo samples stepped."""
        return self._ints.item(_TICKS)

    @property
    def force(self) -> float:
        """Coupling force, N (compressive +)."""
        return self._state["force"].item()

    @property
    def coupled(self) -> int | None:
        """Index of the coupled test actuator (None: the load is free)."""
        k = self._state["coupled"].item()
        return None if k == NO_COUPLING else k

    # -- the axis interface (called by the Galil servo loop) --------------------------------

    def set_outputs(self, bits: int) -> None:
        """Output bits: the coupling's solenoids engage the load on one actuator."""
        c = self.params.coupling
        self.outputs = bits
        if bits & (1 << (c.nominal_output - 1)):
            target = 0
        elif bits & (1 << (c.faulty_output - 1)):
            target = 1
        else:
            target = None
        if target != self.coupled:
            s = self._state
            s["coupled"] = NO_COUPLING if target is None else target
            if target is not None:  # the electromagnet engages at zero force
                s["x0"], s["y0"] = self.actuators[target].position, self.load.position
            s["force"] = 0.0

    def step(self, volts: list[float], dt: float) -> None:
        """Apply each actuator's command voltage for one sample of ``dt`` s."""
        physics.stand_step(self._acts, self._state, self._faults, self._history,
                           np.asarray(volts, dtype=np.float64), dt)

    def run_samples(self, axes: np.ndarray, axis_history: np.ndarray, n: int, dt: float,
                    first_sample: int, record_every: int, records: np.ndarray,
                    monitors: np.ndarray) -> int:
        """The controller's servo and this stand together for ``n`` samples (compiled)."""
        return kernel.run_samples(self._acts, self._state, self._faults, self._history,
                                  axes, axis_history, n, dt, first_sample, record_every,
                                  records, monitors)

    def _window(self, first_tick: int, last_tick: int) -> np.ndarray:
        """History rows of ticks ``first_tick..last_tick`` as a (rows, tracks) array."""
        ring = self._history
        a, b = first_tick % HISTORY, last_tick % HISTORY
        return ring[a : b + 1] if a <= b else np.concatenate((ring[a:], ring[: b + 1]))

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
        """Whether a position sensor fault is injected."""
        return self._encoder_faults

    def position_sensor_error(self, axis: int) -> int:
        """Counts between the reading the host sees and the true encoder.

        Sensor faults are injected in software between the sensor and the acquisition, as
        on the FLEA stand: the Galil's servo keeps closing on the true encoder, so a stuck
        position reading is a wrong number in the data, not a runaway axis.
        """
        return self.encoder(axis) - self.actuators[axis].encoder()

    def analog_input(self, channel: int) -> float:
        """An analog input's volts: the current monitors on AN1–3."""
        if 1 <= channel <= 3:
            amps = np.array([[self.actuators[channel - 1].current]])
            return float(self._monitor(amps, np.array([self.t]), (channel - 1,))[0, 0])
        return 0.0

    def monitor_volts(self, amps: np.ndarray, times: np.ndarray) -> np.ndarray:
        """The three current monitors for ``amps`` (samples × actuators) at ``times``.

        Each reading with its noise, the line's interference (the environment's; the sensor
        fault, injected after the line, holds a stuck reading still) and any sensor fault,
        clamped to the input's ±10 V.
        """
        return self._monitor(amps, times, (0, 1, 2))

    def _monitor(self, amps: np.ndarray, times: np.ndarray,
                 channels: tuple[int, ...]) -> np.ndarray:
        """Monitors ``channels`` (actuator indices), one column of ``amps`` each."""
        # The noise is taken sample by sample, channel by channel, from draws made a few
        # thousand at a time by a generator of its own.
        need = amps.size
        if not need:
            return np.zeros(amps.shape)
        taken = []
        while need:
            if self._current_i >= self._current_noise.size:
                self._current_noise = (self.params.noise.current
                                       * self._current_rng.standard_normal(4096))
                self._current_i = 0
            i = self._current_i
            take = min(need, self._current_noise.size - i)
            taken.append(self._current_noise[i : i + take])
            self._current_i = i + take
            need -= take
        noise = taken[0] if len(taken) == 1 else np.concatenate(taken)
        readings = amps + noise.reshape(amps.shape)
        if self._monitor_pickup.active:  # on the line, in amperes' worth of monitor volts
            pickup = self._monitor_pickup.volts(np.asarray(times, dtype=np.float64),
                                                SERVO_RATE)
            readings += pickup[:, None] / CURRENT_MONITOR
        for j, k in enumerate(channels):
            for f in self._sensor_faults.get(self._current_names[k], ()):
                readings[:, j] = f.apply_block(times, readings[:, j])
        readings *= CURRENT_MONITOR
        return np.maximum(np.minimum(readings, 10.0), -10.0, out=readings)

    def digital_inputs(self) -> int:
        """The digital inputs (none active)."""
        return 0xFF

    # -- sensors for the DAQ cards ------------------------------------------------------------

    def sample(self, sensor: str, times: np.ndarray, noise: bool = True) -> np.ndarray:
        """Sensor readings in physical units (N, g, °C) at ``times``, within recent history.

        Times must lie between the oldest kept servo sample and the stand's present.
        ``noise=False`` gives the noise-free reading (what tests compare the DAQ against).
        """
        return self.sample_many((sensor,), times, noise)[0]

    def _plan(self, sensors: tuple[str, ...], coupled: int | None) -> tuple[np.ndarray, ...]:
        """How :func:`.sensing.readings` computes these sensors with this coupling."""
        p = self.params
        rows, sigmas = zip(*(sensing.plan(s, p.noise, p.vibration,
                                          p.environment.structure_vibration)
                             for s in sensors), strict=True)
        loaded = f"accel_{ROLES[coupled]}" if coupled is not None else None
        return (np.array(rows), np.array(sigmas), np.array([s == loaded for s in sensors]))

    def sample_many(self, sensors: tuple[str, ...] | list[str], times: np.ndarray,
                    noise: bool = True) -> np.ndarray:
        """:meth:`sample` for several sensors at the same ``times`` (one card scan).

        One row per sensor, computed together (:func:`.sensing.readings`) from one history window.
        """
        if times.size == 0:
            return np.zeros((len(sensors), 0))
        lo = max(0, self.ticks - HISTORY + 1)
        t_first = self._history[lo % HISTORY][0]
        dt = (self.t - t_first) / max(self.ticks - lo, 1)
        k_a = max(lo, int((times[0] - t_first) / dt) + lo - 2)
        k_b = min(self.ticks, int((times[-1] - t_first) / dt) + lo + 2)
        window = self._window(k_a, k_b)
        key = (tuple(sensors), self.coupled)
        plan = self._plans.get(key)
        if plan is None:
            plan = self._plans[key] = self._plan(*key)
        plans, sigmas, coupled = plan
        draws = (self.rng.standard_normal((len(sensors), times.size)) if noise
                 else np.zeros((0, times.size)))
        values = np.empty((len(sensors), times.size))
        sensing.readings(window, times, plans, sigmas, coupled, draws, self._vibration,
                         self._tones, values)
        for k, sensor in enumerate(sensors):
            for f in self._sensor_faults.get(sensor, ()):
                values[k] = f.apply_block(times, values[k])
        return values

    def stuck_from(self, sensor: str) -> float | None:
        """When ``sensor``'s reading is stuck (a stuck-sensor fault's onset), or None.

        The FLEA injected its sensor faults in the data-acquisition software, after the
        card: a stuck reading is the acquisition repeating one value, which the line's
        interference then cannot move. The card holds it (:class:`~emulators.ni6259.card.
        NI6259Card`); the other kinds act on the sensor's value here.
        """
        onsets = [f.onset for f in self._sensor_faults.get(sensor, ()) if f.kind == "stuck"]
        return min(onsets) if onsets else None

    # -- what the tests and the bridge read directly ---------------------------------------

    def temperatures(self, role: str) -> tuple[float, float, float]:
        """Winding, housing and nut temperature of ``role``."""
        act = self.actuators[ROLES.index(role)]
        return act.t_winding, act.t_housing, act.t_nut

    @property
    def motor_failed(self) -> bool:
        """Whether any motor has failed."""
        return any(a.motor_failed for a in self.actuators)

    def describe(self) -> dict[str, float]:
        """Time, force and currents (for status lines)."""
        return {"t": self.t, "force": self.force,
                **{f"{r}_current": a.current for r, a in zip(ROLES, self.actuators, strict=True)}}


def flea_stand(seed: int = 0, faults: FaultSchedule | None = None) -> Stand:
    """The shipped FLEA stand with articles drawn by ``seed``."""
    return Stand(load_parameters(seed=seed), faults, seed=seed)


__all__ = ["Stand", "flea_stand"]
