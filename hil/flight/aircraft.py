"""The aircraft adapter: aircraft state in, test-actuator position and ERITS-based load out.

ERITS (the paper's equation 8): ``(Ω·R·√(ρ/ρ_SL) − V_i) · √(W0 / (Nz·W))`` — the retreating
blade tip's speed in indicated terms at the reference blade loading; low ERITS means the
retreating blade works near stall, which is where pitch-link loads climb. A small UAV's log is
carried onto a helicopter-like envelope by configuration (``data/aircraft.toml``): airspeed
through reference speeds, load factor compressed into the helicopter's range, density from the
measured pressure. Load tables per flight regime are looked up with clamping, never
extrapolated; the regime (level flight or pull-up) is classified with hysteresis.

The pitch-link load is delivered as the paper's Figs. 14–15 show it: a mean plus the
variation of its regime, the ERITS-indexed tables giving both. The rotor's once-per-rev
variation (4.3 Hz on a UH-60) is beyond the load actuator's force loop, so it is carried down
to ``variation_hz``, with its amplitude bounded so its slope stays inside the loop's slew.
Every bound that acts (ERITS at the load-factor floor, the stand's force range, the slope)
sets a flag bit on the sample, and a replay records an event where a bound starts to act.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from drivers.streams import SampleBlock

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

RHO_SL = 1.225  # kg/m³
KT = 0.514444  # m/s per knot
FT = 0.3048  # m per foot
REGIMES = ("level", "pull_up")
OUT_CHANNELS = ("position_setpoint", "force_setpoint", "erits", "regime", "nz_heli",
                "airspeed_heli", "density", "flags", "load_mean", "load_amplitude")
OUT_UNITS = ("m", "N", "ft/s", "code", "g", "kt", "kg/m3", "bits", "N", "N")
#: Adapter flag bits, above the aircraft state's own (``drivers.mavlink.state``).
FLAG_ERITS_BOUND = 1 << 8  # Nz at or below the ERITS floor: ERITS taken at the floor
FLAG_LOAD_CLAMP = 1 << 9  # mean ± variation beyond the stand's force range: clamped
FLAG_SLOPE_BOUND = 1 << 10  # variation amplitude cut to the force loop's slew
#: What each bound's event says when it starts to act.
BOUND_EVENTS = {FLAG_ERITS_BOUND: "ERITS bounded: load factor at or below the ERITS floor",
                FLAG_LOAD_CLAMP: "load setpoint clamped to the stand's force range",
                FLAG_SLOPE_BOUND: "load variation cut to what the force loop can follow"}


def load_config(path: str | Path | None = None) -> dict:
    """The aircraft configuration (``data/aircraft.toml`` or the file at ``path``)."""
    if path is None:
        text = resources.files("hil").joinpath("data/aircraft.toml").read_text()
    else:
        text = Path(path).read_text()
    cfg = tomllib.loads(text)
    for regime in REGIMES:
        table = cfg["loads"][regime]
        e = np.asarray(table["erits"])
        if (len(e) != len(table["load"]) or len(e) != len(table.get("mean", ()))
                or np.any(np.diff(e) <= 0)):
            raise ValueError(f"aircraft config: loads.{regime} needs rising ERITS, one load "
                             "(peak to peak) and one mean each")
    return cfg


def erits(omega: float, radius: float, density: float, v_indicated: float, nz: float,
          weight: float, weight_nominal: float) -> float:
    """Equation 8, in the units given (m/s with m and rad/s; ft/s with ft)."""
    if nz <= 0:
        raise ValueError(f"ERITS needs a positive load factor, not {nz:g} g")
    return (omega * radius * math.sqrt(density / RHO_SL) - v_indicated) * math.sqrt(
        weight_nominal / (nz * weight))


def isa_density(press_hpa: float) -> float:
    """Density from pressure with the ISA temperature at that pressure altitude."""
    p = press_hpa * 100.0
    temperature = 288.15 * (p / 101325.0) ** 0.190263
    return p / (287.05 * temperature)


def table_load(cfg: dict, regime: str, value: float, column: str = "load") -> float:
    """Pitch-link peak-to-peak load (``load``) or mean (``mean``) at ``value`` ERITS.

    Clamps to the table's ends.
    """
    table = cfg["loads"][regime]
    return float(np.interp(value, table["erits"], table[column]))


def variation(t: float, mean: float, amplitude: float, hz: float) -> float:
    """The delivered load at stand time ``t``: the regime's mean plus its variation.

    Live and replay both call this with stand time, so the same bytes give the same force.
    """
    return mean + amplitude * math.sin(2.0 * math.pi * hz * t)


class RegimeClassifier:
    """Level flight or pull-up, with hysteresis on Nz and a hold time on entry."""

    def __init__(self, cfg: dict) -> None:
        r = cfg["regimes"]
        self.enter, self.exit, self.hold = r["pull_up_enter_nz"], r["pull_up_exit_nz"], r[
            "pull_up_hold_s"]
        self.regime = "level"
        self._above_since: float | None = None

    def update(self, t: float, nz: float) -> str:
        """The regime after a load factor ``nz`` at time ``t`` (with the table's hold times)."""
        if self.regime == "level":
            if nz > self.enter:
                if self._above_since is None:
                    self._above_since = t
                if t - self._above_since >= self.hold:
                    self.regime = "pull_up"
            else:
                self._above_since = None
        elif nz < self.exit:
            self.regime = "level"
            self._above_since = None
        return self.regime


@dataclass
class ServoCalibration:
    """A servo's PWM → −1…1, from the vehicle's SERVOn_MIN/TRIM/MAX/REVERSED."""

    minimum: float = 1100.0
    trim: float = 1500.0
    maximum: float = 1900.0
    reversed: bool = False

    @classmethod
    def from_params(cls, params: dict[str, float], channel: int) -> ServoCalibration:
        """The calibration of servo output ``channel`` from the vehicle's parameters."""
        p = f"SERVO{channel}_"
        return cls(params.get(p + "MIN", 1100.0), params.get(p + "TRIM", 1500.0),
                   params.get(p + "MAX", 1900.0), bool(params.get(p + "REVERSED", 0.0)))

    def normalise(self, pwm: float) -> float:
        """A PWM value as −1…+1 about trim (reversed where the vehicle says so)."""
        if pwm >= self.trim:
            x = (pwm - self.trim) / max(self.maximum - self.trim, 1.0)
        else:
            x = (pwm - self.trim) / max(self.trim - self.minimum, 1.0)
        x = max(-1.0, min(1.0, x))
        return -x if self.reversed else x


class AircraftAdapter:
    """Turns aircraft-state samples into stand setpoints."""

    def __init__(self, cfg: dict | None = None, params: dict[str, float] | None = None) -> None:
        self.cfg = cfg or load_config()
        self.servo = ServoCalibration.from_params(params or {}, self.cfg["stand"]["servo_channel"])
        self.classifier = RegimeClassifier(self.cfg)

    def map_sample(self, t: float, state: dict[str, float]) -> tuple[float, ...]:
        """One state sample → the :data:`OUT_CHANNELS`.

        Force: the mean; the variation is added at stand time by :meth:`force_at`.
        """
        cfg = self.cfg
        m, rotor, stand = cfg["mapping"], cfg["rotor"], cfg["stand"]
        flags = int(state.get("flags", 0))
        v_uav = state.get("airspeed", math.nan)
        v_kt = m["missing_airspeed_kt"] if math.isnan(v_uav) else min(
            v_uav / m["uav_reference_speed"] * m["heli_reference_speed_kt"],
            m["heli_never_exceed_kt"])
        nz_uav = state.get("nz", math.nan)
        nz_uav = 1.0 if math.isnan(nz_uav) else nz_uav
        k = (m["heli_nz_max"] - 1.0) / max(m["uav_nz_max"] - 1.0, 1e-6)
        nz = max(m["heli_nz_min"], min(m["heli_nz_max"], 1.0 + (nz_uav - 1.0) * k))
        press = state.get("press_abs", math.nan)
        source = m["density_source"]
        if source == "fixed" or math.isnan(press):
            rho = m["fixed_density"]
        elif source == "baro" and not math.isnan(state.get("baro_temperature", math.nan)):
            rho = press * 100.0 / (287.05 * (state["baro_temperature"] + 273.15))
        else:
            rho = isa_density(press)
        omega = rotor["omega_rad_s"]
        rpm = state.get("rotor_rpm", math.nan)
        if not math.isnan(rpm) and rpm > 0:
            omega *= rpm / rotor["nominal_rpm"]
        # a push-over unloads the rotor; below the floor eq. 8 grows without bound
        floor = m["erits_nz_floor"]
        if nz < floor:
            flags |= FLAG_ERITS_BOUND
        value = erits(omega, rotor["radius_ft"], rho, v_kt * KT / FT, max(nz, floor),
                      rotor["weight_lb"], rotor["weight_nominal_lb"])
        regime = self.classifier.update(t, nz)
        scale = stand["newtons_per_pitch_link_lb"]
        mean = table_load(cfg, regime, value, "mean") * scale
        amplitude = 0.5 * table_load(cfg, regime, value) * scale
        slope_cap = stand["variation_slew_fraction"] * stand["force_slew"] / (
            2.0 * math.pi * stand["variation_hz"])
        if amplitude > slope_cap:
            amplitude, flags = slope_cap, flags | FLAG_SLOPE_BOUND
        limit = stand["max_force"]
        if abs(mean) + amplitude > limit:
            flags |= FLAG_LOAD_CLAMP
            mean = max(-limit, min(limit, mean))
            amplitude = max(0.0, limit - abs(mean))
        pwm = state.get(f"servo{stand['servo_channel']}", math.nan)
        position = 0.0 if math.isnan(pwm) else self.servo.normalise(pwm) * stand[
            "stroke_amplitude"]
        return (position, mean, value, float(REGIMES.index(regime)), nz, v_kt, rho,
                float(flags), mean, amplitude)

    def force_at(self, t: float, mean: float, amplitude: float) -> float:
        """The load setpoint at stand time ``t`` (N)."""
        return variation(t, mean, amplitude, self.cfg["stand"]["variation_hz"])

    def setpoints(self, state: SampleBlock, rate: float, start: float | None = None,
                  stream: str = "aircraft.setpoints") -> SampleBlock:
        """Setpoints at the stand's control rate, zero-order held between vehicle samples."""
        t_vehicle = state.times()
        rows = [self.map_sample(float(t), dict(zip(state.channels, row, strict=True)))
                for t, row in zip(t_vehicle, state.data, strict=True)]
        mapped = np.array(rows)
        t0 = float(t_vehicle[0]) if start is None else start
        n = max(1, int((t_vehicle[-1] - t0) * rate) + 1)
        grid = t0 + np.arange(n) / rate
        idx = np.clip(np.searchsorted(t_vehicle, grid, side="right") - 1, 0, len(rows) - 1)
        held = np.ascontiguousarray(mapped[idx])
        # an autopilot's servo can step; the stand's actuator cannot: slew the position
        step = self.cfg["stand"]["max_speed"] / rate
        x = held[:, 0]
        previous = 0.0  # the stand starts at mid-stroke: the first setpoint is slewed too
        for i in range(x.size):
            x[i] = previous = previous + max(-step, min(step, x[i] - previous))
        # the load too: a regime change steps the mean, and the force loop slews its
        # setpoint anyway; the recorded setpoint is then the one delivered
        f_step = self.cfg["stand"]["force_slew"] / rate
        f = held[:, 1]
        previous = 0.0
        for i in range(f.size):
            target = self.force_at(i / rate, held[i, 8], held[i, 9])
            f[i] = previous = previous + max(-f_step, min(f_step, target - previous))
        return SampleBlock(stream, t0, rate, OUT_CHANNELS, OUT_UNITS, held)


class FlightProfile:
    """A stand profile (position, force, moving) that plays a flight's setpoints."""

    shape = "flight"

    def __init__(self, setpoints: SampleBlock, duration: float | None = None) -> None:
        self.block = setpoints
        self.rate = setpoints.rate or 100.0
        self.t0 = setpoints.t0
        self.duration = duration or setpoints.n_samples / self.rate
        self._x = setpoints.column("position_setpoint")
        self._f = setpoints.column("force_setpoint")

    def _index(self, t: float) -> int:
        # the loop asks at t = k/rate: int(t * rate) lands on k − 1 for a third of the ks
        # (0.29 · 100 = 28.999…), which skipped samples and stepped the servo
        return max(0, min(self.block.n_samples - 1, math.floor(t * self.rate + 1e-6)))

    def position(self, t: float) -> float:
        """Setpoint position (m) at stand time ``t``."""
        return float(self._x[self._index(t)])

    def force(self, t: float) -> float:
        """Setpoint force (N) at stand time ``t``."""
        return float(self._f[self._index(t)])

    #: a flight has no duty cycle for the prognoser's covariance to repeat
    duty_period: float | None = None

    def moving(self, t: float) -> bool:
        """Always True: a flight never rests."""
        return True
