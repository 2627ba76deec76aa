"""The DMC-4030 servo sample, compiled: the motion profiler and the PID filter of each axis.

Why compiled: in lockstep the stand runs 1024 servo samples per stand second on each of three
axes, and in Python the profiler and filter alone were a third of a lockstep stand's wall
time. Every axis's state therefore lives in one record of a numpy structured array
(:data:`AXIS_STATE`) and the per-sample logic here is numba-compiled; :class:`~.axis.Axis`
is the command layer's view of one record, and calls these same functions for the commands
that change the profile (ST, AB, MO), so there is one implementation of each rule.

The profiler turns PA/PR/JG/PT commands into a reference position RP under AC, DC and SP
(trapezoids), optionally smoothed by IT (S-curve); ST decelerates at DC, a limit switch at SD,
AB stops at once. The servo filter is Galil's: per sample the DAC code is
``4·KP·e + 4·KD·(e − e_prev) + KI/2·Σe`` and the command voltage is that code times
20 V / 65536, clamped to TL (TK for a short peak). Off-on-error (OE) turns the motor off when
|TE| exceeds ER.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from drivers.galil import record as rec
from drivers.numba_cache import depends_on

depends_on(__file__, rec)

DAC_VOLTS = 20.0 / 65536.0
#: TV is a moving average over about 0.25 s (256 samples at TM 1000).
TV_WINDOW = 256
#: Counts between encoder index pulses: a 1000-line encoder in quadrature, once a turn.
INDEX_COUNTS = 4000
#: TK's peak torque is allowed for about this many samples of saturation.
PEAK_SAMPLES = 1000

# Stop codes (SC).
SC_RUNNING = 0
SC_DONE = 1
SC_FORWARD_LIMIT = 2
SC_REVERSE_LIMIT = 3
SC_STOP = 4
SC_ABORT = 7
SC_OFF_ON_ERROR = 8
SC_HOMED = 10

#: Profiler modes as the compiled code knows them; the command layer uses the names.
MODES = ("", "PA", "PR", "JG", "HM")
MODE_NONE, MODE_PA, MODE_PR, MODE_JG, MODE_HM = range(len(MODES))

#: The parameters the servo reads, mirrored from the command layer's values.
PARAMETER_FIELDS = (
    ("kp", np.float64), ("ki", np.float64), ("kd", np.float64), ("tl", np.float64),
    ("tk", np.float64), ("il", np.float64), ("of", np.float64), ("er", np.float64),
    ("oe", np.int64), ("mt", np.float64), ("ld", np.int64), ("fl", np.float64),
    ("bl", np.float64), ("sd", np.float64), ("ac", np.float64), ("dc", np.float64),
    ("sp", np.float64), ("hv", np.float64), ("it", np.float64), ("pt", np.int64),
    ("jg", np.float64), ("gr", np.float64),
    #: GA: the master axis of an electronic gear (−1: none), and whether the follower
    #: takes the master's commanded position (``GA CA``) rather than its encoder (``GA A``)
    ("ga", np.int64), ("ga_commanded", np.bool_),
)
#: The servo's own state, which only the servo and the motion commands change.
STATE_FIELDS = (
    ("ref", np.float64),  # profiler output, counts
    ("rp", np.float64),  # after IT smoothing: the reference position RP
    ("vel", np.float64),  # profiler velocity, counts/s
    ("target", np.float64), ("tt", np.float64), ("integral", np.float64), ("tv", np.float64),
    ("stop_decel", np.float64),
    ("tp", np.int64), ("td", np.int64), ("te", np.int64), ("e_prev", np.int64),
    ("offset", np.int64),  # DP: encoder count → TP
    ("aux_offset", np.int64), ("peak_count", np.int64), ("hm_phase", np.int64),
    ("hm_dir", np.int64), ("stop_code", np.int64), ("pending_code", np.int64),
    ("hist_i", np.int64),
    ("gear_prev", np.float64),  # the master's position at the last sample (GA/GR)
    #: encoder counts between index pulses (once a revolution), and the raw count at the
    #: last sample of an index search (FI, HM's last phase)
    ("index_counts", np.int64), ("index_prev", np.int64),
    #: counts between the position the servo closes on and the one the host reads: a
    #: position-sensor fault injected in software, as the FLEA stand injects its sensor
    #: faults, leaves the servo on the true encoder
    ("sensor_error", np.int64),
    ("mode", np.int64),
    ("motor_off", np.bool_), ("profiling", np.bool_), ("stopping", np.bool_),
    ("profile_done", np.bool_), ("final_decel", np.bool_), ("error_exceeded", np.bool_),
    ("forward_active", np.bool_), ("reverse_active", np.bool_), ("home_active", np.bool_),
    ("hm_state", np.bool_),
)
AXIS_STATE = np.dtype(list(PARAMETER_FIELDS + STATE_FIELDS))

#: What the data record needs of each axis, one int per field, in record order.
RECORD_FIELDS = ("status", "switches", "stop_code", "reference_position", "motor_position",
                 "position_error", "aux_position", "velocity_x64", "torque_code")


def new_axes(n_axes: int) -> tuple[np.ndarray, np.ndarray]:
    """Power-up state of ``n_axes`` axes and their TV histories."""
    axes = np.zeros(n_axes, AXIS_STATE)
    axes["jg"] = 25000.0
    axes["ga"] = -1
    axes["index_counts"] = INDEX_COUNTS
    axes["motor_off"] = True  # safe power-up: the host must SH before moving
    axes["pending_code"] = SC_DONE
    axes["stop_code"] = SC_DONE
    return axes, np.zeros((n_axes, TV_WINDOW), np.int64)


# -- commands the servo also gives itself ---------------------------------------------------

@njit(cache=True)
def turn_off(a) -> None:
    """``MO``: motor off, servo and integrator cleared."""
    a.motor_off = True
    a.tt = 0.0
    a.integral = 0.0


@njit(cache=True)
def stop(a, code: int, decel: float) -> None:
    """Decelerated stop (ST, limit switches)."""
    if a.profiling and not a.profile_done:
        a.stopping = True
        a.stop_decel = decel
        a.pending_code = code
        a.stop_code = code  # SC names the reason as soon as the stop begins


@njit(cache=True)
def finish(a, code: int) -> None:
    """End the profile with stop code ``code``."""
    a.profiling = False
    a.stopping = False
    a.profile_done = True
    a.final_decel = False
    a.vel = 0.0
    if a.pt != 1:
        a.mode = MODE_NONE
    a.stop_code = code


@njit(cache=True)
def abort(a) -> None:
    """``AB``: end the profile at once where it is."""
    if a.profiling:
        a.vel = 0.0
        a.rp = a.ref
        finish(a, SC_ABORT)
    if a.oe & 1:
        turn_off(a)
        a.stop_code = SC_ABORT


@njit(cache=True)
def direction(a) -> int:
    """Which way the axis is (or is about to be) travelling: +1, −1 or 0."""
    if a.vel:
        return 1 if a.vel > 0 else -1
    if a.mode == MODE_JG:
        return (a.jg > 0) - (a.jg < 0)
    d = a.target - a.ref
    return (d > 0) - (d < 0)


# -- the profiler -----------------------------------------------------------------------------

@njit(cache=True)
def _arrive(a) -> None:
    if a.pt == 1:  # position tracking: stay in the mode, waiting for the next PA
        a.vel = 0.0
        return
    a.profile_done = True
    a.pending_code = SC_DONE


@njit(cache=True)
def _ramp(a, goal: float, dt: float) -> None:
    """Change velocity toward ``goal`` at AC (speeding up) or DC (slowing down)."""
    v = a.vel
    rate = a.ac if abs(goal) > abs(v) and goal * v >= 0 else a.dc
    dv = rate * dt
    a.vel = goal if abs(goal - v) <= dv else v + math.copysign(dv, goal - v)
    a.ref += a.vel * dt


@njit(cache=True)
def _home(a, dt: float) -> None:
    # HM — phase 1: toward the home-switch edge at SP (forward when the input is active);
    # phase 2: decelerate past it; phase 3: creep back at HV to the edge; phase 4 (also
    # where FI starts): on at HV to the encoder's index pulse, whose position becomes 0
    # and the stop code 10.
    if a.hm_phase == 1:
        if not a.hm_dir:
            a.hm_dir = 1 if a.home_active else -1
            a.hm_state = a.home_active
        _ramp(a, a.hm_dir * a.sp, dt)
        if a.home_active != a.hm_state:
            a.hm_phase = 2
    elif a.hm_phase == 2:
        _ramp(a, 0.0, dt)
        if a.vel == 0.0:
            a.hm_phase = 3
            a.hm_state = a.home_active
    elif a.hm_phase == 3:
        a.vel = -a.hm_dir * a.hv
        a.ref += a.vel * dt
        if a.home_active != a.hm_state:
            a.hm_dir = -a.hm_dir
            a.hm_phase = 4
            a.index_prev = a.tp - a.offset
    else:
        a.vel = a.hm_dir * a.hv
        a.ref += a.vel * dt
        raw = a.tp - a.offset
        n = a.index_counts
        before, now = a.index_prev // n, raw // n
        a.index_prev = raw
        if before != now:
            index = max(before, now) * n  # the pulse between the two samples
            shift = a.tp - (raw - index)
            a.offset = -index
            a.tp = raw - index
            a.ref -= shift
            a.rp -= shift
            a.vel = 0.0
            a.hm_phase = 0
            a.hm_dir = 0
            a.profile_done = True
            a.pending_code = SC_HOMED


@njit(cache=True)
def _profile(a, dt: float) -> None:
    v = a.vel
    if a.stopping:
        dv = a.stop_decel * dt
        v = 0.0 if abs(v) <= dv else v - math.copysign(dv, v)
        step = v * dt
        d = a.target - a.ref
        if (a.mode == MODE_PA or a.mode == MODE_PR) and step * d > 0 and abs(step) >= abs(d):
            # a stop in the final slow-down of a move ends where the move would have:
            # ST never carries the axis past the target it was already stopping at
            a.ref = a.target
            v = 0.0
        else:
            a.ref += step
        a.vel = v
        if v == 0.0:
            a.profile_done = True
        return
    if a.mode == MODE_JG:
        _ramp(a, a.jg, dt)
        return
    if a.mode == MODE_HM:
        _home(a, dt)
        return
    # PA / PR / PT: trapezoid toward the target.
    d = a.target - a.ref
    s = (d > 0) - (d < 0)
    if s == 0 and v == 0.0:
        _arrive(a)
        return
    if v * s < 0:
        v += s * a.dc * dt  # reversing (a PT target moved behind us)
        a.final_decel = False
    else:
        speed = abs(v)
        speed = max(a.sp, speed - a.dc * dt) if speed > a.sp else min(
            a.sp, speed + a.ac * dt
        )
        cap = math.sqrt(2.0 * a.dc * abs(d))
        a.final_decel = cap < speed
        v = s * min(speed, cap)
    step = v * dt
    if s and v * s >= 0 and abs(step) >= abs(d):
        a.ref = a.target
        a.vel = 0.0
        _arrive(a)
        return
    a.ref += step
    a.vel = v


@njit(cache=True)
def _check_limits(a) -> None:
    if a.stopping and (a.pending_code == SC_FORWARD_LIMIT or a.pending_code == SC_REVERSE_LIMIT):
        return
    v = a.vel
    if v > 0 and (a.forward_active or a.ref >= a.fl):
        stop(a, SC_FORWARD_LIMIT, a.sd)
        if a.forward_active and a.oe & 2:
            turn_off(a)
    elif v < 0 and (a.reverse_active or a.ref <= a.bl):
        stop(a, SC_REVERSE_LIMIT, a.sd)
        if a.reverse_active and a.oe & 2:
            turn_off(a)


# -- one servo sample -------------------------------------------------------------------------

@njit(cache=True)
def gear(axes) -> None:
    """Electronic gearing (GA/GR), once per sample before the axes' servo samples.

    Each follower's reference moves by GR times its master's step since the last sample.
    """
    for k in range(axes.size):
        a = axes[k]
        if a.ga < 0:
            continue
        m = axes[a.ga]
        now = m.rp if a.ga_commanded else float(m.tp)
        step = now - a.gear_prev
        a.gear_prev = now
        if a.gr and not a.motor_off:
            a.ref += a.gr * step
            a.rp += a.gr * step


@njit(cache=True)
def sample(a, history, dt: float, encoder: int, aux: int, forward: bool, reverse: bool,
           home: bool) -> float:
    """Advance one axis one servo sample; return the command voltage for the amplifier."""
    a.tp = encoder + a.offset
    a.td = aux + a.aux_offset
    a.forward_active = forward and not (a.ld & 1)
    a.reverse_active = reverse and not (a.ld & 2)
    a.home_active = home
    if a.profiling:
        if not a.profile_done:
            _profile(a, dt)
            _check_limits(a)
        it = a.it
        a.rp = a.ref if it >= 1.0 else a.rp + it * (a.ref - a.rp)
        if a.profile_done and abs(a.ref - a.rp) < 0.5:
            a.rp = a.ref
            finish(a, a.pending_code)
    # TV: average velocity over the last TV_WINDOW samples.
    i = a.hist_i
    a.tv = (a.tp - history[i]) / (TV_WINDOW * dt)
    history[i] = a.tp
    a.hist_i = (i + 1) % TV_WINDOW
    e = round(a.rp) - a.tp
    a.te = e
    if a.motor_off:
        a.e_prev = e
        a.tt = 0.0
        return 0.0
    a.integral += e
    ki = a.ki
    i_volts = 0.5 * ki * a.integral * DAC_VOLTS
    if ki and abs(i_volts) > a.il:  # integrator limit IL: stop the windup
        i_volts = math.copysign(a.il, i_volts)
        a.integral = i_volts / (0.5 * ki * DAC_VOLTS)
    volts = (4.0 * a.kp * e + 4.0 * a.kd * (e - a.e_prev)) * DAC_VOLTS + i_volts
    volts += a.of
    a.e_prev = e
    limit = a.tl
    if a.tk > a.tl and a.peak_count < PEAK_SAMPLES:
        limit = a.tk
    if abs(volts) > limit:
        volts = math.copysign(limit, volts)
        a.peak_count += 1
    elif a.peak_count:
        a.peak_count -= 1
    a.tt = volts
    a.error_exceeded = a.er >= 0 and abs(e) > a.er
    if a.error_exceeded and a.oe & 1:
        turn_off(a)
        if a.profiling:
            a.rp = a.ref
            finish(a, SC_OFF_ON_ERROR)
        a.stop_code = SC_OFF_ON_ERROR
        return 0.0
    return volts


# -- reporting --------------------------------------------------------------------------------

@njit(cache=True)
def switches(a) -> int:
    """The TS / record switch byte (limit bits 1 while the switch is inactive)."""
    bits = 0
    if a.profiling:
        bits |= 0x80
    if a.error_exceeded:
        bits |= 0x40
    if a.motor_off:
        bits |= 0x20
    if not a.forward_active:
        bits |= 0x08
    if not a.reverse_active:
        bits |= 0x04
    if a.home_active:
        bits |= 0x02
    return bits


@njit(cache=True)
def record_switches(a) -> int:
    """The record's switch byte of an axis."""
    bits = 0
    if not a.forward_active:
        bits |= rec.SWITCH_FORWARD_LIMIT
    if not a.reverse_active:
        bits |= rec.SWITCH_REVERSE_LIMIT
    if a.home_active:
        bits |= rec.SWITCH_HOME
    if abs(a.mt) >= 2:
        bits |= rec.SWITCH_STEPPER
    return bits


@njit(cache=True)
def status_word(a) -> int:
    """The record's status word of an axis."""
    w = 0
    if a.profiling:
        w |= rec.STATUS_MOVING
        if a.mode == MODE_PA or a.mode == MODE_PR:
            w |= rec.STATUS_PA_PR
        if a.mode == MODE_PA:
            w |= rec.STATUS_PA_ONLY
        if a.mode == MODE_HM:
            w |= rec.STATUS_HOMING
        if direction(a) < 0:
            w |= rec.STATUS_NEGATIVE
        if a.stopping:
            w |= rec.STATUS_STOPPING
        if a.final_decel:
            w |= rec.STATUS_FINAL_DECEL
        if a.vel and abs(a.vel) >= (abs(a.jg) if a.mode == MODE_JG else a.sp):
            w |= rec.STATUS_SLEWING
    if a.motor_off:
        w |= rec.STATUS_MOTOR_OFF
    return w


@njit(cache=True)
def record_axis(a, out) -> None:
    """The axis's part of a data record (:data:`RECORD_FIELDS`) into ``out``."""
    out[0] = status_word(a)
    out[1] = record_switches(a)
    out[2] = a.stop_code & 0xFF
    out[3] = round(a.rp)
    out[4] = a.tp + a.sensor_error
    out[5] = a.te
    out[6] = a.td
    out[7] = int(a.tv * 64)
    out[8] = max(-32768, min(32767, round(a.tt * 3276.8)))


@njit(cache=True)
def record_all(axes, out) -> None:
    """Every axis's record fields into ``out``."""
    for k in range(axes.size):
        record_axis(axes[k], out[k])
