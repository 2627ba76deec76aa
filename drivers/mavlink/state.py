"""The aircraft-state vector and how each MAVLink / DataFlash message updates it.

One state sample is emitted per servo-output message (SERVO_OUTPUT_RAW, or RCOU in a
DataFlash log), stamped with that message's vehicle time; every other field holds its
latest value (zero-order hold on vehicle time). Values that fail their range check are not
used: the field keeps its last good value and the sample carries a flag bit.
"""

from __future__ import annotations

import math

N_SERVOS = 16
STATE_CHANNELS = (*(f"servo{i}" for i in range(1, N_SERVOS + 1)),
                  "airspeed", "press_abs", "baro_temperature", "nz", "nz_raw",
                  "roll", "pitch", "yaw", "rotor_rpm", "mode", "flags")
STATE_UNITS = (*("us",) * N_SERVOS, "m/s", "hPa", "degC", "g", "g", "rad", "rad", "rad",
               "rpm", "mode", "bits")

# flag bits: which check a sample failed (or what it lacks)
FLAG_PWM = 1 << 0  # a servo value outside 800–2200 µs
FLAG_AIRSPEED = 1 << 1
FLAG_PRESSURE = 1 << 2
FLAG_NZ = 1 << 3
FLAG_NO_AIRSPEED = 1 << 4  # no airspeed seen yet
FLAG_NO_PRESSURE = 1 << 5
FLAG_NO_NZ = 1 << 6
FLAG_AFTER_BAD_DATA = 1 << 7  # the first sample after a BAD_DATA burst

RANGES = {"pwm": (800.0, 2200.0), "airspeed": (0.0, 150.0), "press_abs": (300.0, 1100.0),
          "nz": (-5.0, 5.0), "rpm": (0.0, 100_000.0)}
#: MAVLink's MAV_AUTOPILOT_INVALID (a heartbeat of something that is not an autopilot) and
#: MAV_COMP_ID_AUTOPILOT1 (the component an autopilot sends from).
MAV_AUTOPILOT_INVALID = 8
MAV_COMP_AUTOPILOT = 1
#: Nz low-pass: multicopter vibration and landings give ±4 g spikes; 2 Hz keeps manoeuvres.
NZ_CUTOFF_HZ = 2.0


#: seconds after which SERVO_OUTPUT_RAW.time_usec (a uint32 of microseconds) wraps
SERVO_TIME_WRAP = 2**32 / 1e6


class StateBuilder:
    """Folds messages into the state; ``rows`` collects the emitted samples."""

    def __init__(self) -> None:
        self.servo = [math.nan] * N_SERVOS
        self.airspeed = math.nan
        self.press_abs = math.nan
        self.baro_temperature = math.nan
        self.nz = math.nan
        self.nz_raw = math.nan
        self.roll = self.pitch = self.yaw = math.nan
        self.rpm = math.nan
        self.mode = math.nan
        self._nz_t: float | None = None
        self.pending_flags = 0
        self.rows: list[tuple[float, list[float]]] = []
        self.range_failures: dict[str, int] = {}
        self.params: dict[str, float] = {}
        self.other_heartbeats = 0  # heartbeats not from the autopilot (not the flight mode)
        self._servo_wraps = 0
        self._servo_t: float | None = None

    def servo_time(self, time_usec: int) -> float:
        """SERVO_OUTPUT_RAW's time (s since boot), unwrapped.

        Its ``time_usec`` is a uint32, which a vehicle's clock carries past every 71.6 minutes; a
        flight longer than that would otherwise jump back to zero in mid-air.
        """
        t = time_usec / 1e6 + self._servo_wraps * SERVO_TIME_WRAP
        if self._servo_t is not None and t < self._servo_t - SERVO_TIME_WRAP / 2:
            self._servo_wraps += 1
            t += SERVO_TIME_WRAP
        self._servo_t = t
        return t

    def _fail(self, what: str) -> None:
        self.range_failures[what] = self.range_failures.get(what, 0) + 1

    def _ok(self, key: str, value: float) -> bool:
        lo, hi = RANGES[key]
        good = math.isfinite(value) and lo <= value <= hi
        if not good:
            self._fail(key)
        return good

    def accel(self, t: float, nz_raw: float) -> None:
        """A normal-load-factor sample at vehicle time ``t`` (a bad one flags the next row)."""
        if not self._ok("nz", nz_raw):
            self.pending_flags |= FLAG_NZ
            return
        self.nz_raw = nz_raw
        if self._nz_t is None or math.isnan(self.nz) or t <= self._nz_t:
            self.nz = nz_raw
        else:
            dt = t - self._nz_t
            tau = 1.0 / (2 * math.pi * NZ_CUTOFF_HZ)
            self.nz += (nz_raw - self.nz) * dt / (tau + dt)
        self._nz_t = t

    def set_airspeed(self, v: float) -> None:
        """An airspeed sample (m/s); a bad one flags the next row."""
        if self._ok("airspeed", v):
            self.airspeed = v
        else:
            self.pending_flags |= FLAG_AIRSPEED

    def set_pressure(self, hpa: float, temperature: float) -> None:
        """A static pressure (hPa) and the barometer's temperature; a bad one flags the next row."""
        if self._ok("press_abs", hpa):
            self.press_abs = hpa
            self.baro_temperature = temperature
        else:
            self.pending_flags |= FLAG_PRESSURE

    def set_rpm(self, rpm: float) -> None:
        """A rotor speed (rpm); −1, the vehicle's "no sensor", is ignored."""
        if rpm >= 0 and self._ok("rpm", rpm):  # −1 means "no sensor"
            self.rpm = rpm

    def servos(self, t: float, values: list[float]) -> None:
        """The servo outputs at vehicle time ``t``: one state row."""
        flags = self.pending_flags
        self.pending_flags = 0
        for i, v in enumerate(values[:N_SERVOS]):
            if v == 0 or v == 65535:  # unused output
                continue
            if self._ok("pwm", float(v)):
                self.servo[i] = float(v)
            else:
                flags |= FLAG_PWM
        if math.isnan(self.airspeed):
            flags |= FLAG_NO_AIRSPEED
        if math.isnan(self.press_abs):
            flags |= FLAG_NO_PRESSURE
        if math.isnan(self.nz):
            flags |= FLAG_NO_NZ
        self.rows.append((t, [*self.servo, self.airspeed, self.press_abs, self.baro_temperature,
                              self.nz, self.nz_raw, self.roll, self.pitch, self.yaw, self.rpm,
                              self.mode, float(flags)]))


def apply_mavlink(sb: StateBuilder, msg) -> None:
    """A MAVLink (tlog / UDP) message into the state."""
    kind = msg.get_type()
    if kind == "SERVO_OUTPUT_RAW":
        if getattr(msg, "port", 0) != 0:
            return
        values = [getattr(msg, f"servo{i}_raw", 0) or 0 for i in range(1, N_SERVOS + 1)]
        sb.servos(sb.servo_time(msg.time_usec), values)
    elif kind == "VFR_HUD":
        sb.set_airspeed(float(msg.airspeed))
    elif kind == "SCALED_PRESSURE":
        sb.set_pressure(float(msg.press_abs), msg.temperature / 100.0)
    elif kind in ("RAW_IMU", "SCALED_IMU"):
        t = (msg.time_usec / 1e6) if kind == "RAW_IMU" else msg.time_boot_ms / 1e3
        sb.accel(t, -msg.zacc / 1000.0)
    elif kind == "ATTITUDE":
        sb.roll, sb.pitch, sb.yaw = float(msg.roll), float(msg.pitch), float(msg.yaw)
    elif kind == "RPM":
        sb.set_rpm(float(msg.rpm1))
    elif kind == "HEARTBEAT":
        # the flight mode is the autopilot's own: ground stations, cameras, gimbals and
        # companion computers send heartbeats too (MAV_AUTOPILOT_INVALID, other components)
        if msg.autopilot != MAV_AUTOPILOT_INVALID and msg.get_srcComponent() == MAV_COMP_AUTOPILOT:
            sb.mode = float(msg.custom_mode)
        else:
            sb.other_heartbeats += 1
    elif kind == "PARAM_VALUE":
        sb.params[str(msg.param_id).rstrip("\x00")] = float(msg.param_value)


def dataflash_time(msg) -> float:
    """A DataFlash message's vehicle time (s).

    ``TimeUS`` since ArduPilot 3.3, ``TimeMS`` before it (the log's FMT records say which a log
    has).
    """
    us = getattr(msg, "TimeUS", None)
    if us is not None:
        return us / 1e6
    ms = getattr(msg, "TimeMS", None)
    if ms is not None:
        return ms / 1e3
    raise ValueError(f"{msg.get_type()} has neither TimeUS nor TimeMS")


def dataflash_servos(msg) -> list[float]:
    """RCOU's outputs: ``C1``… (ArduPilot 3.3 on), ``Ch1``… or ``Chan1``… (older logs)."""
    fields = set(msg.get_fieldnames())
    for prefix in ("C", "Ch", "Chan"):
        if f"{prefix}1" in fields:
            return [getattr(msg, f"{prefix}{i}", 0) or 0 for i in range(1, N_SERVOS + 1)]
    raise ValueError(f"RCOU has no servo fields ({', '.join(sorted(fields))})")


def apply_dataflash(sb: StateBuilder, msg) -> None:
    """An ArduPilot DataFlash message into the state, whichever generation wrote it."""
    kind = msg.get_type()
    if kind == "RCOU":
        sb.servos(dataflash_time(msg), dataflash_servos(msg))
    elif kind == "ARSP":
        sb.set_airspeed(float(msg.Airspeed))
    elif kind == "BARO":
        sb.set_pressure(float(msg.Press) / 100.0, float(msg.Temp))
    elif kind == "IMU":
        sb.accel(dataflash_time(msg), -float(msg.AccZ) / 9.80665)
    elif kind == "ATT":
        sb.roll, sb.pitch, sb.yaw = (math.radians(float(msg.Roll)),
                                     math.radians(float(msg.Pitch)), math.radians(float(msg.Yaw)))
    elif kind == "RPM":
        sb.set_rpm(float(msg.rpm1))
    elif kind == "HELI":
        sb.set_rpm(float(getattr(msg, "ERRPM", -1)))
    elif kind == "MODE":
        sb.mode = float(getattr(msg, "ModeNum", getattr(msg, "Mode", math.nan)))
    elif kind == "PARM":
        sb.params[str(msg.Name)] = float(msg.Value)
