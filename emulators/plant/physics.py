"""The stand's per-servo-sample physics, compiled.

Why compiled: the Galil servo closes its loop on this physics 1024 times a stand second, and
a lockstep run goes as fast as the two together. The actuators' state lives in a structured
array (:data:`ACTUATOR_STATE`), the stand's in a one-record array (:data:`STAND_STATE`) and the
DAQ cards' history in a numpy ring (:data:`TRACKS` columns); :class:`~.actuator.Actuator` and
:class:`~.stand.Stand` are the views the rest of the code reads. The equations are the ones
:mod:`.actuator` documents (the paper's Model 1 and eq. 5).

The physics knows nothing of the controller: :mod:`.kernel` closes the servo's loop on it.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

TWO_PI = 2.0 * math.pi
#: Below this speed Coulomb friction fades linearly (keeps the explicit step from chattering).
STICTION_SPEED = 2.0  # rad/s
#: The thermal nodes are integrated every this many mechanical steps, from the energy the
#: steps deposited: their time constants are tens of seconds, the servo's step a millisecond.
THERMAL_EVERY = 8
HISTORY = 1 << 15  # servo samples kept for the DAQ cards (32 s at TM 1000)
#: The history ring's columns, one row per servo sample.
TRACKS = ("t", "force", "speed_nominal", "speed_faulty", "phase_nominal", "phase_faulty",
          "tc_nut_nominal", "tc_housing_nominal", "tc_nut_faulty", "tc_housing_faulty",
          "spall_nominal", "spall_faulty", "jam_nominal", "jam_faulty")
NO_COUPLING = -1
#: Component fault kinds in the compiled fault table (column 0).
JAM, SPALL, MOTOR_FAILURE = range(3)
COMPONENT_KINDS = ("jam", "spall", "motor_failure")

#: One actuator's parameters (from :class:`~.parameters.ActuatorParameters` and the bus) and
#: state.
ACTUATOR_STATE = np.dtype([
    ("lead", np.float64), ("efficiency", np.float64), ("inertia", np.float64),
    ("viscous", np.float64), ("coulomb", np.float64), ("torque_constant", np.float64),
    ("resistance", np.float64), ("resistance_tempco", np.float64),
    ("amplifier_gain", np.float64), ("current_limit", np.float64), ("half_stroke", np.float64),
    ("winding_capacity", np.float64), ("housing_capacity", np.float64),
    ("winding_to_housing", np.float64), ("housing_to_ambient", np.float64),
    ("nut_capacity", np.float64), ("nut_to_ambient", np.float64),
    ("insulation_temperature", np.float64), ("insulation_time", np.float64),
    ("insulation_doubling", np.float64),
    ("bus", np.float64), ("ambient", np.float64), ("metres_per_rad", np.float64),
    ("counts_per_rad", np.float64),
    # state
    ("angle", np.float64),  # rad
    ("speed", np.float64),  # rad/s
    ("current", np.float64),  # A, measured by the current sensor (amplifier output)
    ("torque", np.float64),  # N·m, made by the motor
    ("t_winding", np.float64), ("t_housing", np.float64), ("t_nut", np.float64),
    ("insulation_used", np.float64),  # fraction of insulation life used (1 = short)
    ("jam_force", np.float64),  # N of friction at the nut (set from the faults)
    ("friction_power", np.float64), ("jam_power", np.float64),
    ("copper_j", np.float64),  # energy deposited since the last thermal step, J
    ("friction_j", np.float64), ("jam_j", np.float64), ("heat_dt", np.float64),
    ("heat_n", np.int64),
    ("r_hot", np.float64),  # winding resistance at its present temperature
    ("motor_failed", np.bool_),  # current diverted to a sink: no torque
    ("winding_shorted", np.bool_),
])

#: The stand's own parameters and state (one record).
STAND_STATE = np.dtype([
    ("t", np.float64), ("force", np.float64), ("x0", np.float64), ("y0", np.float64),
    ("phase_nominal", np.float64), ("phase_faulty", np.float64),
    ("coupled", np.int64),  # index of the coupled test actuator, or NO_COUPLING
    ("ticks", np.int64),
    ("stiffness", np.float64), ("damping", np.float64), ("per_turn", np.float64),
    ("jam_asymmetry", np.float64), ("jam_friction", np.float64), ("jam_preload", np.float64),
    ("jam_reference", np.float64), ("jam_exponent", np.float64),
    ("spall_friction", np.float64),
    # the environment (:class:`~.parameters.EnvironmentParameters`): the room's temperature
    # cycle, the coupling's free play, and three acceleration-load tones on the load path
    ("ambient0", np.float64), ("ambient_swing", np.float64), ("ambient_omega", np.float64),
    ("backlash_half", np.float64), ("disturbance", np.float64),
    ("disturbance_w0", np.float64), ("disturbance_w1", np.float64),
    ("disturbance_w2", np.float64), ("disturbance_p0", np.float64),
    ("disturbance_p1", np.float64), ("disturbance_p2", np.float64),
])


@njit(cache=True)
def resistance(a) -> float:
    """Winding resistance at its present temperature (changes only with a thermal step)."""
    return a.resistance * (1.0 + a.resistance_tempco * (a.t_winding - 25.0))


@njit(cache=True)
def encoder(a) -> int:
    """Encoder counts, rounded."""
    return math.floor(a.angle * a.counts_per_rad + 0.5)


@njit(cache=True)
def _heat(a) -> None:
    dt = a.heat_dt
    copper = a.copper_j / dt
    friction = a.friction_j / dt
    jam = a.jam_j / dt
    a.copper_j = 0.0
    a.friction_j = 0.0
    a.jam_j = 0.0
    a.heat_dt = 0.0
    a.heat_n = 0
    to_housing = (a.t_winding - a.t_housing) / a.winding_to_housing
    a.t_winding += dt * (copper - to_housing) / a.winding_capacity
    to_ambient = (a.t_housing - a.ambient) / a.housing_to_ambient
    a.t_housing += dt * (to_housing + friction - to_ambient) / a.housing_capacity
    a.t_nut += dt * (jam - (a.t_nut - a.ambient) / a.nut_to_ambient) / a.nut_capacity
    a.r_hot = resistance(a)
    over = a.t_winding - a.insulation_temperature
    if over > 0 and not a.winding_shorted:
        a.insulation_used += dt / a.insulation_time * 2.0 ** (over / a.insulation_doubling)
        if a.insulation_used >= 1.0:
            a.winding_shorted = True
            a.motor_failed = True


@njit(cache=True)
def actuator_step(a, volts: float, force: float, dt: float) -> None:
    """Advance the mechanics by ``dt`` with ``force`` (N, compressive +) at the nut."""
    w = a.speed
    r_hot = a.r_hot
    i = a.amplifier_gain * volts
    if i > a.current_limit:
        i = a.current_limit
    elif i < -a.current_limit:
        i = -a.current_limit
    # External force through the screw: the motor needs F·lead/(2π η) to drive a load,
    # and sees only F·lead·η/(2π) when the load drives it.
    tau_f = force * a.metres_per_rad
    tau_f = tau_f / a.efficiency if tau_f * w >= 0 else tau_f * a.efficiency
    fade = w / STICTION_SPEED if abs(w) < STICTION_SPEED else math.copysign(1.0, w)
    tau_c = (a.coulomb + a.jam_force * a.metres_per_rad) * fade
    # Viscous friction implicit: stable at any sample time. The new speed is
    # w1 = free + gain·i, with the motor's torque the only term in i.
    damp = 1.0 + dt * a.viscous / a.inertia
    free = (w + dt * (-tau_f - tau_c) / a.inertia) / damp
    gain = 0.0 if a.motor_failed else dt * a.torque_constant / a.inertia / damp
    if i * w > 0:
        # Motoring: the bus must cover the winding's drop and the back-EMF, taken at the
        # sample's *new* speed. Taken at the old one, a winding whose back-EMF swings by more
        # than its drop in one sample (the load motor: Kt²·dt/(J·R) = 2.2) chattered between
        # its limit and the command every other sample, and a monitor read on alternate
        # samples saw only one phase: 1.2 A with the torque of 0.5 A.
        sign = math.copysign(1.0, i)
        most = (a.bus - a.torque_constant * sign * free) / (r_hot + a.torque_constant * gain)
        if most < 0.0:
            most = 0.0
        if abs(i) > most:
            i = sign * most
    a.current = i
    tau_m = 0.0 if a.motor_failed else a.torque_constant * i
    a.torque = tau_m
    w = free + gain * i
    a.speed = w
    a.angle += w * dt
    friction = abs(a.coulomb * fade * w) + a.viscous * w * w
    jam = abs(a.jam_force * a.metres_per_rad * fade * w)
    a.friction_power = friction
    a.jam_power = jam
    if not a.motor_failed:
        a.copper_j += i * i * r_hot * dt
    a.friction_j += friction * dt
    a.jam_j += jam * dt
    a.heat_dt += dt
    a.heat_n += 1
    if a.heat_n >= THERMAL_EVERY:
        _heat(a)


@njit(cache=True)
def fault_level(onset: float, magnitude: float, growth: float, t: float) -> float:
    """A component fault's severity at time ``t`` (0 before onset)."""
    if t < onset:
        return 0.0
    return magnitude * (1.0 + growth * (t - onset))


@njit(cache=True)
def level_sum(faults, kind: int, actuator: int, t: float) -> float:
    """Summed severity of the faults of one kind on one actuator (schedule order)."""
    total = 0.0
    for f in range(faults.shape[0]):
        if faults[f, 0] == kind and faults[f, 1] == actuator:
            total += fault_level(faults[f, 2], faults[f, 3], faults[f, 4], t)
    return total


@njit(cache=True)
def _has(faults, kind: int, actuator: int) -> bool:
    for f in range(faults.shape[0]):  # noqa: SIM110 - a loop compiles, a generator does not
        if faults[f, 0] == kind and faults[f, 1] == actuator:
            return True
    return False


@njit(cache=True)
def jam_friction(s, press: float) -> float:
    """Friction at the nut of a unit jam with ``press`` N on the ball train.

    The jammed balls skid under the preload plus the external load; the skid friction grows
    as a power of that contact load (``jam_exponent``, 1 for Coulomb's law), normalised at
    ``jam_reference`` newtons so ``jam_friction`` keeps its meaning of friction per newton
    there.
    """
    contact = s.jam_preload + press
    return s.jam_friction * s.jam_reference * (contact / s.jam_reference) ** s.jam_exponent


@njit(cache=True)
def _mechanical_faults(acts, s, faults, t: float, force: float) -> None:
    """Jam friction, spall drag and dead motors at time ``t`` (before the step)."""
    k = s.coupled
    for n in range(acts.size):
        act = acts[n]
        on = force if (n == 2 or n == k) and k != NO_COUPLING else 0.0
        if not act.motor_failed and _has(faults, MOTOR_FAILURE, n):
            for f in range(faults.shape[0]):
                if faults[f, 0] == MOTOR_FAILURE and faults[f, 1] == n and fault_level(
                        faults[f, 2], faults[f, 3], faults[f, 4], t) > 0:
                    act.motor_failed = True
                    break
        jammed = _has(faults, JAM, n)
        if jammed:
            level = level_sum(faults, JAM, n, t)
            sign = 1 if on > 0 else -1 if on < 0 else 0
            press = abs(on) * (1.0 + s.jam_asymmetry * sign)
            act.jam_force = level * jam_friction(s, press)
        if _has(faults, SPALL, n):
            drag = s.spall_friction * level_sum(faults, SPALL, n, t)
            act.jam_force = (act.jam_force if jammed else 0.0) + drag


@njit(cache=True)
def record_history(acts, s, faults, history) -> None:
    """The DAQ cards' row of this servo sample."""
    t = s.t
    row = history[s.ticks % HISTORY]
    row[0] = t
    row[1] = s.force
    row[2] = acts[0].speed
    row[3] = acts[1].speed
    row[4] = s.phase_nominal
    row[5] = s.phase_faulty
    row[6] = acts[0].t_nut
    row[7] = acts[0].t_housing
    row[8] = acts[1].t_nut
    row[9] = acts[1].t_housing
    row[10] = level_sum(faults, SPALL, 0, t)
    row[11] = level_sum(faults, SPALL, 1, t)
    row[12] = level_sum(faults, JAM, 0, t)
    row[13] = level_sum(faults, JAM, 1, t)


@njit(cache=True)
def stand_step(acts, s, faults, history, volts, dt: float) -> None:
    """One servo sample of the whole stand: coupling force, faults, three actuators, heat."""
    t = s.t
    force = 0.0
    k = s.coupled
    nom, fau, load = acts[0], acts[1], acts[2]
    if k != NO_COUPLING:
        test = acts[k]
        stretch = (test.angle * test.metres_per_rad - s.x0) + (
            load.angle * load.metres_per_rad - s.y0)
        half = s.backlash_half
        if half == 0.0:
            force = s.stiffness * stretch + s.damping * (
                test.speed * test.metres_per_rad + load.speed * load.metres_per_rad)
        elif abs(stretch) > half:  # in contact past the free play
            force = s.stiffness * (stretch - math.copysign(half, stretch)) + s.damping * (
                test.speed * test.metres_per_rad + load.speed * load.metres_per_rad)
        if s.disturbance != 0.0:
            force += s.disturbance * (math.sin(s.disturbance_w0 * t + s.disturbance_p0)
                                      + math.sin(s.disturbance_w1 * t + s.disturbance_p1)
                                      + math.sin(s.disturbance_w2 * t + s.disturbance_p2))
    if s.ambient_swing != 0.0:
        ambient = s.ambient0 + s.ambient_swing * math.sin(s.ambient_omega * t)
        nom.ambient = fau.ambient = load.ambient = ambient
    s.force = force
    if faults.shape[0]:
        _mechanical_faults(acts, s, faults, t, force)
    actuator_step(nom, volts[0], force if k == 0 else 0.0, dt)
    actuator_step(fau, volts[1], force if k == 1 else 0.0, dt)
    actuator_step(load, volts[2], 0.0 if k == NO_COUPLING else force, dt)
    s.phase_nominal += s.per_turn * abs(nom.speed) * dt
    s.phase_faulty += s.per_turn * abs(fau.speed) * dt
    s.t = t + dt
    s.ticks += 1
    record_history(acts, s, faults, history)
