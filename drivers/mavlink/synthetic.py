"""Synthetic flights written as tlogs with pymavlink, for tests, benchmarks and demos.

:func:`make_tlog`: a steady flight with known airspeed, load factor (optionally a 2 g
pull-up), static pressure and servo output, plus the SERVO1_MIN/TRIM/MAX/REVERSED
parameters the adapter needs — the figures a test computes by hand.

:func:`make_flight`: a flight as a pilot and the air give it, seeded — cruise at changing
airspeeds, climbs and descents, turbulence (band-limited noise on the load factor, the
airspeed and the control surface), pitch doublets and steps, and pull-ups that change the
flight regime — what the nominal model and the thresholds must hold on.
"""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink


class _Sink:
    """The encoder's output file: packets are taken with ``pack()``, not written here."""

    def write(self, data: bytes) -> None:
        return None


def make_tlog(path: Path, seconds: float = 10.0, airspeed: float = 25.0, nz: float = 1.0,
              press: float = 1013.25, pwm: int = 1700, pull_up: tuple[float, float] | None = None,
              rate: float = 20.0) -> Path:
    """A tlog of a steady flight: known airspeed, load factor, pressure and servo output."""
    mav = mavlink.MAVLink(_Sink(), srcSystem=1, srcComponent=1)
    wall0 = 1.7e9
    records = []

    def put(t: float, msg) -> None:
        records.append(struct.pack(">Q", int((wall0 + t) * 1e6)) + msg.pack(mav))

    put(0.0, mav.heartbeat_encode(1, 3, 0, 0, 0))
    for name, value in (("SERVO1_MIN", 1100.0), ("SERVO1_TRIM", 1500.0),
                        ("SERVO1_MAX", 1900.0), ("SERVO1_REVERSED", 0.0)):
        put(0.0, mav.param_value_encode(name.encode(), value, 9, 4, 0))
    for k in range(int(seconds * rate)):
        t = k / rate
        boot_ms = int(1000 + t * 1000)
        z = nz
        if pull_up and pull_up[0] <= t < pull_up[1]:
            z = 2.0
        put(t, mav.vfr_hud_encode(airspeed, airspeed, 0, 50, 100.0, 0.0))
        put(t, mav.scaled_pressure_encode(boot_ms, press, 0.0, 3500))
        put(t, mav.raw_imu_encode(boot_ms * 1000, 0, 0, int(-1000 * z), 0, 0, 0, 0, 0, 0))
        put(t, mav.servo_output_raw_encode((boot_ms * 1000) % 2**32, 0, pwm, 1500, 1500, 1500,
                                           1500, 1500, 1500, 1500))
    path.write_bytes(b"".join(records))
    return path


def _band_noise(rng: np.random.Generator, n: int, rate: float, corner_hz: float) -> np.ndarray:
    """Unit-variance noise low-passed at ``corner_hz`` (two first-order stages).

    Turbulence and a pilot's corrections are smooth at a servo's update rate.
    """
    alpha = 1.0 - np.exp(-2.0 * np.pi * corner_hz / rate)
    x = rng.standard_normal(n)
    for _ in range(2):
        y = np.empty(n)
        acc = 0.0
        for k in range(n):
            acc += alpha * (x[k] - acc)
            y[k] = acc
        x = y
    return x / max(float(np.std(x)), 1e-12)


def flight_history(seconds: float, seed: int, rate: float = 25.0) -> dict[str, np.ndarray]:
    """The seeded flight of :func:`make_flight` as arrays on its ``rate`` grid.

    t (s), airspeed (m/s), nz (g), press (hPa), pwm (servo 1, µs).
    """
    rng = np.random.default_rng(seed)
    n = int(seconds * rate)
    t = np.arange(n) / rate
    # airspeed: legs of 20–60 s at 15–30 m/s, joined by smooth changes, plus gusts
    airspeed = np.empty(n)
    leg_end, target, v = 0.0, 22.0, 22.0
    for k in range(n):
        if t[k] >= leg_end:
            leg_end = t[k] + rng.uniform(20.0, 60.0)
            target = rng.uniform(15.0, 30.0)
        v += (target - v) / (5.0 * rate)
        airspeed[k] = v
    airspeed += 1.0 * _band_noise(rng, n, rate, 0.3)
    # pitch control: trim, turbulence corrections, doublets and steps
    # turbulence that comes and goes: calm legs, and gusty ones with three times the activity
    gustiness = 0.5 + 2.5 * np.abs(_band_noise(rng, n, rate, 0.02)) / 2.0
    pwm = 1500.0 + rng.uniform(-60.0, 60.0) + 12.0 * gustiness * _band_noise(rng, n, rate, 0.8)
    nz = 1.0 + 0.08 * _band_noise(rng, n, rate, 2.0)
    k = int(rng.uniform(5.0, 15.0) * rate)
    while k < n:
        kind = rng.choice(["doublet", "step", "pull_up"])
        length = int(rng.uniform(2.0, 5.0) * rate)
        end = min(n, k + length)
        size = rng.uniform(80.0, 250.0) * rng.choice([-1.0, 1.0])
        if kind == "doublet":
            half = (end - k) // 2
            pwm[k:k + half] += size
            pwm[k + half:end] -= size
        elif kind == "step":
            pwm[k:end] += size
        else:  # a pull-up: the elevator back, the load factor up to 1.6–2.4 g
            g = rng.uniform(1.6, 2.4)
            ramp = np.sin(np.linspace(0.0, np.pi, end - k))
            nz[k:end] += (g - 1.0) * ramp
            pwm[k:end] += abs(size) * ramp
        k = end + int(rng.uniform(5.0, 20.0) * rate)
    # altitude: climbs and descents of 1–3 m/s between 100 and 600 m
    climb = np.clip(2.0 * _band_noise(rng, n, rate, 0.02), -3.0, 3.0)
    altitude = np.clip(300.0 + np.cumsum(climb) / rate, 100.0, 600.0)
    press = 1013.25 * (1.0 - 2.25577e-5 * altitude) ** 5.25588
    return {"t": t, "airspeed": np.clip(airspeed, 0.0, 40.0), "nz": nz, "press": press,
            "pwm": np.clip(np.round(pwm), 1100, 1900)}


def make_flight(path: Path, seconds: float = 120.0, seed: int = 0, rate: float = 25.0) -> Path:
    """A tlog of the seeded flight of :func:`flight_history`, as pymavlink writes one.

    A heartbeat a second, the servo parameters, then the messages at ``rate``.
    """
    h = flight_history(seconds, seed, rate)
    mav = mavlink.MAVLink(_Sink(), srcSystem=1, srcComponent=1)
    wall0 = 1.7e9
    records = []

    def put(t: float, msg) -> None:
        records.append(struct.pack(">Q", int((wall0 + t) * 1e6)) + msg.pack(mav))

    for name, value in (("SERVO1_MIN", 1100.0), ("SERVO1_TRIM", 1500.0),
                        ("SERVO1_MAX", 1900.0), ("SERVO1_REVERSED", 0.0)):
        put(0.0, mav.param_value_encode(name.encode(), value, 9, 4, 0))
    for k, t in enumerate(h["t"]):
        boot_ms = int(1000 + t * 1000)
        if k % int(rate) == 0:
            put(t, mav.heartbeat_encode(1, 3, 0, 10, 4))
        put(t, mav.vfr_hud_encode(h["airspeed"][k], h["airspeed"][k], 0, 50, 300.0, 0.0))
        put(t, mav.scaled_pressure_encode(boot_ms, h["press"][k], 0.0, 2500))
        put(t, mav.raw_imu_encode(boot_ms * 1000, 0, 0, int(-1000 * h["nz"][k]), 0, 0, 0, 0,
                                  0, 0))
        # a uint32 of microseconds: it wraps after 71.6 minutes, as a vehicle's does
        put(t, mav.servo_output_raw_encode((boot_ms * 1000) % 2**32, 0, int(h["pwm"][k]),
                                           1500, 1500, 1500, 1500, 1500, 1500, 1500))
    path.write_bytes(b"".join(records))
    return path


#: DataFlash message layouts of two generations: (name, format, columns). ArduPilot 3.3
#: moved from millisecond ``TimeMS`` and RCOU ``Ch1``…``Ch8`` to ``TimeUS`` and ``C1``…``C14``.
_DATAFLASH = {
    "old": (("PARM", "Nf", "Name,Value"),
            ("RCOU", "IHHHHHHHH", "TimeMS," + ",".join(f"Ch{i}" for i in range(1, 9))),
            ("ARSP", "Iff", "TimeMS,Airspeed,DiffPress"),
            ("BARO", "Iffcf", "TimeMS,Alt,Press,Temp,CRt"),
            ("IMU", "Iffffff", "TimeMS,GyrX,GyrY,GyrZ,AccX,AccY,AccZ")),
    "new": (("PARM", "QNf", "TimeUS,Name,Value"),
            ("RCOU", "Q" + "H" * 14, "TimeUS," + ",".join(f"C{i}" for i in range(1, 15))),
            ("ARSP", "Qff", "TimeUS,Airspeed,DiffPress"),
            ("BARO", "Qffcf", "TimeUS,Alt,Press,Temp,CRt"),
            ("IMU", "Qffffff", "TimeUS,GyrX,GyrY,GyrZ,AccX,AccY,AccZ")),
}
#: DataFlash format characters as struct codes (ArduPilot's LogStructure.h).
_DF_STRUCT = {"B": "B", "b": "b", "H": "H", "h": "h", "I": "I", "i": "i", "Q": "Q", "q": "q",
              "f": "f", "d": "d", "n": "4s", "N": "16s", "Z": "64s", "c": "h", "C": "H",
              "e": "i", "E": "I", "L": "i", "M": "B"}
_DF_HEAD = b"\xa3\x95"


def _dataflash_rows(generation: str, seconds: float, airspeed: float, nz: float,
                    press: float, pwm: int, rate: float):
    """The messages of a steady DataFlash flight: (name, t, values) in log order."""
    for name, value in (("SERVO1_MIN", 1100.0), ("SERVO1_TRIM", 1500.0),
                        ("SERVO1_MAX", 1900.0), ("SERVO1_REVERSED", 0.0)):
        yield "PARM", 0.0, (name.encode(), value)
    channels = 8 if generation == "old" else 14
    for k in range(int(seconds * rate)):
        t = 1.0 + k / rate
        yield "RCOU", t, (pwm, *([1500] * (channels - 1)))
        yield "ARSP", t, (airspeed, 0.0)
        yield "BARO", t, (100.0, press * 100.0, 35.0, 0.0)
        yield "IMU", t, (0.0, 0.0, 0.0, 0.0, 0.0, -9.80665 * nz)


def make_dataflash_text(path: Path, generation: str = "new", seconds: float = 10.0,
                        airspeed: float = 25.0, nz: float = 1.0, press: float = 1013.25,
                        pwm: int = 1700, rate: float = 20.0) -> Path:
    """The flight of :func:`make_dataflash` as a DataFlash *text* log.

    A ``.log``, what Mission Planner exports: ``FMT`` lines, then one comma-separated line per
    message.
    """
    layouts = _DATAFLASH[generation]
    lines = ["FMT, 128, 89, FMT, BBnNZ, Type,Length,Name,Format,Columns"]
    for n, (name, fmt, columns) in enumerate(layouts, start=129):
        size = 3 + struct.calcsize("<" + "".join(_DF_STRUCT[c] for c in fmt))
        lines.append(f"FMT, {n}, {size}, {name}, {fmt}, {columns}")
    old = generation == "old"
    for name, t, values in _dataflash_rows(generation, seconds, airspeed, nz, press, pwm, rate):
        stamp = [] if (name == "PARM" and old) else [int(t * 1e3) if old else int(t * 1e6)]
        text = [v.decode() if isinstance(v, bytes) else f"{v:g}" if isinstance(v, float)
                else str(v) for v in values]
        lines.append(", ".join([name, *map(str, stamp), *text]))
    path.write_text("\n".join(lines) + "\n")
    return path


def make_dataflash(path: Path, generation: str = "new", seconds: float = 10.0,
                   airspeed: float = 25.0, nz: float = 1.0, press: float = 1013.25,
                   pwm: int = 1700, rate: float = 20.0) -> Path:
    """A DataFlash ``.bin`` of a steady flight, as ``generation`` writes it.

    ``old``: TimeMS, RCOU Ch1…Ch8; ``new``: TimeUS, C1…C14. Its FMT records come first, then the
    data.
    """
    layouts = _DATAFLASH[generation]
    out = bytearray()
    fmt_struct = struct.Struct("<BB4s16s64s")
    out += _DF_HEAD + bytes([128]) + fmt_struct.pack(128, 3 + fmt_struct.size, b"FMT",
                                                     b"BBnNZ",
                                                     b"Type,Length,Name,Format,Columns")
    packers = {}
    for n, (name, fmt, columns) in enumerate(layouts, start=129):
        packer = struct.Struct("<" + "".join(_DF_STRUCT[c] for c in fmt))
        packers[name] = (n, packer, fmt)
        out += _DF_HEAD + bytes([128]) + fmt_struct.pack(n, 3 + packer.size, name.encode(),
                                                         fmt.encode(), columns.encode())
    old = generation == "old"

    def put(name: str, t: float, *values) -> None:
        n, packer, fmt = packers[name]
        stamp = int(t * 1e3) if old else int(t * 1e6)
        fields = list(values) if name == "PARM" and old else [stamp, *values]
        fields = [round(v * 100) if c in "cCeE" else v for v, c in zip(fields, fmt, strict=True)]
        out.extend(_DF_HEAD + bytes([n]) + packer.pack(*fields))

    for name, t, values in _dataflash_rows(generation, seconds, airspeed, nz, press, pwm, rate):
        put(name, t, *values)
    path.write_bytes(bytes(out))
    return path
