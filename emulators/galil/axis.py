"""One DMC-4030 axis: the motion profiler and the PID servo filter, sample by sample.

The profiler turns PA/PR/JG/PT commands into a reference position RP under AC, DC and SP
(trapezoids), optionally smoothed by IT (S-curve); ST decelerates at DC, a limit switch at SD,
AB stops at once. The servo filter is Galil's: per sample the DAC code is
``4·KP·e + 4·KD·(e − e_prev) + KI/2·Σe`` and the command voltage is that code times
20 V / 65536, clamped to TL (TK for a short peak). Off-on-error (OE) turns the motor off when
|TE| exceeds ER.
"""

from __future__ import annotations

import math

from drivers.galil import record as rec

DAC_VOLTS = 20.0 / 65536.0
#: TV is a moving average over about 0.25 s (256 samples at TM 1000).
TV_WINDOW = 256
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


class Axis:
    """State of one axis; the controller calls :meth:`tick` once per servo sample."""

    # Slots: the servo loop reads these a few dozen times per sample per axis.
    __slots__ = (  # noqa: RUF023 - grouped: state, then parameters
        "_hist_i", "_history", "aux_offset", "e_prev", "error_exceeded", "final_decel",
        "forward_active", "hm_dir", "hm_phase", "hm_state", "home_active", "index", "integral",
        "jg", "letter", "mode", "motor_off", "next_mode", "offset", "pa", "peak_count",
        "pending_code", "pr", "profile_done", "profiling", "ref", "reverse_active", "rp",
        "sensor_error", "stop_code", "stop_decel", "stopping", "target", "td", "te", "tp", "tt",
        "tv", "vel",
        # parameters (parameters.toml)
        "kp", "ki", "kd", "tl", "tk", "il", "of", "er", "oe", "mt", "ld", "fl", "bl", "sd",
        "ac", "dc", "sp", "hv", "it", "ag", "pt", "lc",
    )

    def __init__(self, index: int, parameters: dict[str, float]) -> None:
        self.index = index
        self.letter = "ABCDEFGH"[index]
        for attr, value in parameters.items():
            setattr(self, attr, value)
        self.jg = 25000.0
        self.motor_off = True  # safe power-up: the host must SH before moving
        self.profiling = False  # _BG
        self.mode = ""  # "PA", "PR", "JG", "HM"
        self.stopping = False
        self.stop_decel = 0.0
        self.pending_code = SC_DONE
        self.profile_done = False
        self.final_decel = False
        self.stop_code = SC_DONE
        self.ref = 0.0  # profiler output, counts
        self.rp = 0.0  # after IT smoothing: the reference position RP
        self.vel = 0.0  # profiler velocity, counts/s
        self.target = 0.0
        self.pa = 0
        self.pr = 0
        self.offset = 0  # DP: encoder count → TP
        self.aux_offset = 0
        self.tp = 0
        self.td = 0
        #: counts between the position the servo closes on and the one the host reads: a
        #: position-sensor fault injected in software, as the FLEA stand injects its sensor
        #: faults, leaves the servo on the true encoder
        self.sensor_error = 0
        self.te = 0
        self.tt = 0.0
        self.e_prev = 0
        self.integral = 0.0
        self.peak_count = 0
        self.error_exceeded = False
        self.forward_active = False
        self.reverse_active = False
        self.home_active = False
        self.hm_phase = 0
        self.hm_dir = 0
        self.hm_state = False
        self._history = [0] * TV_WINDOW
        self._hist_i = 0
        self.tv = 0.0

    # -- commands ---------------------------------------------------------------------

    def servo_here(self) -> None:
        self.ref = self.rp = float(self.tp)
        self.vel = 0.0
        self.integral = 0.0
        self.e_prev = 0
        self.te = 0
        self.motor_off = False
        self.error_exceeded = False

    def turn_off(self) -> None:
        self.motor_off = True
        self.tt = 0.0
        self.integral = 0.0

    def begin(self, mode: str) -> None:
        """Start a profile; the controller has already checked the BG rules."""
        self.mode = mode
        self.profiling = True
        self.stopping = False
        self.profile_done = False
        self.final_decel = False
        self.stop_code = SC_RUNNING
        if mode == "PA":
            self.target = float(self.pa)
        elif mode == "PR":
            self.target = self.ref + self.pr
        elif mode == "HM":
            self.hm_phase = 1

    def stop(self, code: int = SC_STOP, decel: float | None = None) -> None:
        """Decelerated stop (ST, limit switches)."""
        if self.profiling and not self.profile_done:
            self.stopping = True
            self.stop_decel = self.dc if decel is None else decel
            self.pending_code = code
            self.stop_code = code  # SC names the reason as soon as the stop begins

    def abort(self) -> None:
        if self.profiling:
            self.vel = 0.0
            self.rp = self.ref
            self._finish(SC_ABORT)
        if self.oe & 1:
            self.turn_off()
            self.stop_code = SC_ABORT

    def direction(self) -> int:
        """Which way the axis is (or is about to be) travelling: +1, −1 or 0."""
        if self.vel:
            return 1 if self.vel > 0 else -1
        if self.mode == "JG":
            return (self.jg > 0) - (self.jg < 0)
        d = self.target - self.ref
        return (d > 0) - (d < 0)

    def pending_direction(self, mode: str) -> int:
        if mode == "JG":
            return (self.jg > 0) - (self.jg < 0)
        if mode == "PA":
            d = self.pa - self.ref
        elif mode == "PR":
            d = self.pr
        else:
            return 0
        return (d > 0) - (d < 0)

    # -- per-sample dynamics ------------------------------------------------------------

    def _finish(self, code: int) -> None:
        self.profiling = False
        self.stopping = False
        self.profile_done = True
        self.final_decel = False
        self.vel = 0.0
        self.mode = "" if self.pt != 1 else self.mode
        self.stop_code = code

    def _profile(self, dt: float) -> None:
        v = self.vel
        if self.stopping:
            dv = self.stop_decel * dt
            v = 0.0 if abs(v) <= dv else v - math.copysign(dv, v)
            self.ref += v * dt
            self.vel = v
            if v == 0.0:
                self.profile_done = True
            return
        if self.mode == "JG":
            self._ramp(self.jg, dt)
            return
        if self.mode == "HM":
            self._home(dt)
            return
        # PA / PR / PT: trapezoid toward the target.
        d = self.target - self.ref
        s = (d > 0) - (d < 0)
        if s == 0 and v == 0.0:
            self._arrive()
            return
        if v * s < 0:
            v += s * self.dc * dt  # reversing (a PT target moved behind us)
            self.final_decel = False
        else:
            speed = abs(v)
            speed = max(self.sp, speed - self.dc * dt) if speed > self.sp else min(
                self.sp, speed + self.ac * dt
            )
            cap = math.sqrt(2.0 * self.dc * abs(d))
            self.final_decel = cap < speed
            v = s * min(speed, cap)
        step = v * dt
        if s and v * s >= 0 and abs(step) >= abs(d):
            self.ref = self.target
            self.vel = 0.0
            self._arrive()
            return
        self.ref += step
        self.vel = v

    def _arrive(self) -> None:
        if self.pt == 1:  # position tracking: stay in the mode, waiting for the next PA
            self.vel = 0.0
            return
        self.profile_done = True
        self.pending_code = SC_DONE

    def _ramp(self, goal: float, dt: float) -> None:
        """Change velocity toward ``goal`` at AC (speeding up) or DC (slowing down)."""
        v = self.vel
        rate = self.ac if abs(goal) > abs(v) and goal * v >= 0 else self.dc
        dv = rate * dt
        self.vel = goal if abs(goal - v) <= dv else v + math.copysign(dv, goal - v)
        self.ref += self.vel * dt

    def _home(self, dt: float) -> None:
        # Phase 1: toward the home-switch edge at SP (forward when the input is active);
        # phase 2: decelerate past it; phase 3: creep back at HV; at the edge the position
        # is defined as 0 and the stop code is 10.
        if self.hm_phase == 1:
            if not self.hm_dir:
                self.hm_dir = 1 if self.home_active else -1
                self.hm_state = self.home_active
            self._ramp(self.hm_dir * self.sp, dt)
            if self.home_active != self.hm_state:
                self.hm_phase = 2
        elif self.hm_phase == 2:
            self._ramp(0.0, dt)
            if self.vel == 0.0:
                self.hm_phase = 3
                self.hm_state = self.home_active
        else:
            self.vel = -self.hm_dir * self.hv
            self.ref += self.vel * dt
            if self.home_active != self.hm_state:
                self.offset -= self.tp
                self.ref = self.rp = self.ref - self.tp
                self.tp = 0
                self.vel = 0.0
                self.hm_phase = 0
                self.hm_dir = 0
                self.profile_done = True
                self.pending_code = SC_HOMED

    @property
    def reported_tp(self) -> int:
        """TP as the host reads it (commands, operands, data record)."""
        return self.tp + self.sensor_error

    def tick(self, dt: float, encoder: int, aux: int, forward: bool, reverse: bool,
             home: bool) -> float:
        """Advance one servo sample; return the command voltage for the amplifier."""
        self.tp = encoder + self.offset
        self.td = aux + self.aux_offset
        self.forward_active = forward and not (self.ld & 1)
        self.reverse_active = reverse and not (self.ld & 2)
        self.home_active = home
        if self.profiling:
            if not self.profile_done:
                self._profile(dt)
                self._check_limits()
            it = self.it
            self.rp = self.ref if it >= 1.0 else self.rp + it * (self.ref - self.rp)
            if self.profile_done and abs(self.ref - self.rp) < 0.5:
                self.rp = self.ref
                self._finish(self.pending_code)
        # TV: average velocity over the last TV_WINDOW samples.
        i = self._hist_i
        self.tv = (self.tp - self._history[i]) / (TV_WINDOW * dt)
        self._history[i] = self.tp
        self._hist_i = (i + 1) % TV_WINDOW
        e = round(self.rp) - self.tp
        self.te = e
        if self.motor_off:
            self.e_prev = e
            self.tt = 0.0
            return 0.0
        self.integral += e
        ki = self.ki
        i_volts = 0.5 * ki * self.integral * DAC_VOLTS
        if ki and abs(i_volts) > self.il:  # integrator limit IL: stop the windup
            i_volts = math.copysign(self.il, i_volts)
            self.integral = i_volts / (0.5 * ki * DAC_VOLTS)
        volts = (4.0 * self.kp * e + 4.0 * self.kd * (e - self.e_prev)) * DAC_VOLTS + i_volts
        volts += self.of
        self.e_prev = e
        limit = self.tl
        if self.tk > self.tl and self.peak_count < PEAK_SAMPLES:
            limit = self.tk
        if abs(volts) > limit:
            volts = math.copysign(limit, volts)
            self.peak_count += 1
        elif self.peak_count:
            self.peak_count -= 1
        self.tt = volts
        self.error_exceeded = self.er >= 0 and abs(e) > self.er
        if self.error_exceeded and self.oe & 1:
            self.turn_off()
            if self.profiling:
                self.rp = self.ref
                self._finish(SC_OFF_ON_ERROR)
            self.stop_code = SC_OFF_ON_ERROR
            return 0.0
        return volts

    def _check_limits(self) -> None:
        if self.stopping and self.pending_code in (SC_FORWARD_LIMIT, SC_REVERSE_LIMIT):
            return
        v = self.vel
        if v > 0 and (self.forward_active or self.ref >= self.fl):
            self.stop(SC_FORWARD_LIMIT, self.sd)
            if self.forward_active and self.oe & 2:
                self.turn_off()
        elif v < 0 and (self.reverse_active or self.ref <= self.bl):
            self.stop(SC_REVERSE_LIMIT, self.sd)
            if self.reverse_active and self.oe & 2:
                self.turn_off()

    # -- reporting ------------------------------------------------------------------------

    def switches(self) -> int:
        """The TS / record switch byte (limit bits 1 while the switch is inactive)."""
        bits = 0
        if self.profiling:
            bits |= 0x80
        if self.error_exceeded:
            bits |= 0x40
        if self.motor_off:
            bits |= 0x20
        if not self.forward_active:
            bits |= 0x08
        if not self.reverse_active:
            bits |= 0x04
        if self.home_active:
            bits |= 0x02
        return bits

    def record_switches(self) -> int:
        bits = 0
        if not self.forward_active:
            bits |= rec.SWITCH_FORWARD_LIMIT
        if not self.reverse_active:
            bits |= rec.SWITCH_REVERSE_LIMIT
        if self.home_active:
            bits |= rec.SWITCH_HOME
        if abs(self.mt) >= 2:
            bits |= rec.SWITCH_STEPPER
        return bits

    def status_word(self) -> int:
        w = 0
        if self.profiling:
            w |= rec.STATUS_MOVING
            if self.mode in ("PA", "PR"):
                w |= rec.STATUS_PA_PR
            if self.mode == "PA":
                w |= rec.STATUS_PA_ONLY
            if self.mode == "HM":
                w |= rec.STATUS_HOMING
            if self.direction() < 0:
                w |= rec.STATUS_NEGATIVE
            if self.stopping:
                w |= rec.STATUS_STOPPING
            if self.final_decel:
                w |= rec.STATUS_FINAL_DECEL
            if self.vel and abs(self.vel) >= (abs(self.jg) if self.mode == "JG" else self.sp):
                w |= rec.STATUS_SLEWING
        if self.motor_off:
            w |= rec.STATUS_MOTOR_OFF
        return w
