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
