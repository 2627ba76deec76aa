"""Synthetic flights written as tlogs with pymavlink, for tests, benchmarks and demos.

A steady flight with known airspeed, load factor (optionally a 2 g pull-up), static pressure
and servo output, plus the SERVO1_MIN/TRIM/MAX/REVERSED parameters the adapter needs.
"""

from __future__ import annotations

import struct
from pathlib import Path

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
        put(t, mav.servo_output_raw_encode(boot_ms * 1000, 0, pwm, 1500, 1500, 1500,
                                           1500, 1500, 1500, 1500))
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


def make_dataflash(path: Path, generation: str = "new", seconds: float = 10.0,
                   airspeed: float = 25.0, nz: float = 1.0, press: float = 1013.25,
                   pwm: int = 1700, rate: float = 20.0) -> Path:
    """A DataFlash ``.bin`` of a steady flight, as ``generation`` (``old``: TimeMS, RCOU
    Ch1…Ch8; ``new``: TimeUS, C1…C14) writes it: its FMT records first, then the data."""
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

    for name, value in (("SERVO1_MIN", 1100.0), ("SERVO1_TRIM", 1500.0),
                        ("SERVO1_MAX", 1900.0), ("SERVO1_REVERSED", 0.0)):
        put("PARM", 0.0, name.encode(), value)
    channels = 8 if old else 14
    for k in range(int(seconds * rate)):
        t = 1.0 + k / rate
        put("RCOU", t, pwm, *([1500] * (channels - 1)))
        put("ARSP", t, airspeed, 0.0)
        put("BARO", t, 100.0, press * 100.0, 35.0, 0.0)
        put("IMU", t, 0.0, 0.0, 0.0, 0.0, 0.0, -9.80665 * nz)
    path.write_bytes(bytes(out))
    return path
