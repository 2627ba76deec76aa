"""PX4 ULog (``.ulg``) into the aircraft-state stream, through pyulog.

The topics a PX4 log carries map onto the same state as a MAVLink log's messages:
``actuator_outputs`` (instance 0, PWM µs) gives the servo outputs and one state sample each,
``airspeed`` (or ``airspeed_validated``) the indicated airspeed, ``vehicle_air_data`` the
static pressure and its temperature, ``sensor_combined`` the body-z specific force (FRD: level
flight reads −9.81 m/s²), ``vehicle_attitude`` the attitude and ``vehicle_status`` the
navigation state (the flight mode). All are folded in on the log's own timestamps, in time
order, by the same :class:`~.state.StateBuilder` as every other format.

PX4's output calibration is ``PWM_MAIN_MINn/MAXn/TRIMn/REVn`` (−1 and 0 meaning "the global
``PWM_MIN``/``PWM_MAX``, mid-point trim"); it is handed on as the ``SERVOn_*`` parameters the
adapter reads, so a ULog and an ArduPilot log take the same path from there.
"""

from __future__ import annotations

import contextlib
import io
import math
from pathlib import Path
from typing import Any

import numpy as np

from .log import AircraftLog, LogReport, MavlinkSourceError, state_block
from .state import N_SERVOS, StateBuilder

G = 9.80665
TOPICS = ["actuator_outputs", "airspeed", "airspeed_validated", "vehicle_air_data",
          "sensor_combined", "vehicle_attitude", "vehicle_status"]


def servo_params(params: dict[str, float]) -> dict[str, float]:
    """PX4's PWM_MAIN_* calibration as ArduPilot's SERVOn_* (what the adapter reads)."""
    lo, hi = float(params.get("PWM_MIN", 1000.0)), float(params.get("PWM_MAX", 2000.0))
    out = {}
    for n in range(1, 9):
        mn = float(params.get(f"PWM_MAIN_MIN{n}", -1))
        mx = float(params.get(f"PWM_MAIN_MAX{n}", -1))
        mn = lo if mn < 0 else mn
        mx = hi if mx < 0 else mx
        trim = float(params.get(f"PWM_MAIN_TRIM{n}", 0.0))
        # PX4's trim is a fraction of the range around the mid-point (−1…1)
        out[f"SERVO{n}_MIN"], out[f"SERVO{n}_MAX"] = mn, mx
        out[f"SERVO{n}_TRIM"] = (mn + mx) / 2.0 + trim * (mx - mn) / 2.0
        out[f"SERVO{n}_REVERSED"] = float(params.get(f"PWM_MAIN_REV{n}", 0))
    return out


def _euler(q0: float, q1: float, q2: float, q3: float) -> tuple[float, float, float]:
    roll = math.atan2(2 * (q0 * q1 + q2 * q3), 1 - 2 * (q1 * q1 + q2 * q2))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (q0 * q2 - q3 * q1))))
    yaw = math.atan2(2 * (q0 * q3 + q1 * q2), 1 - 2 * (q2 * q2 + q3 * q3))
    return roll, pitch, yaw


def read_ulog(path: str | Path, stream: str = "aircraft") -> AircraftLog:
    """Read a whole ULog into an aircraft-state block and a report."""
    try:
        from pyulog import ULog
    except ImportError:  # pragma: no cover - a declared dependency
        raise MavlinkSourceError(f"{path}: reading a PX4 ULog needs pyulog") from None
    path = Path(path)
    report = LogReport(str(path), size=path.stat().st_size)
    try:
        with contextlib.redirect_stdout(io.StringIO()):  # pyulog prints its complaints
            ulog = ULog(str(path), TOPICS)
    except Exception as exc:  # pyulog raises whatever its parser meets
        raise MavlinkSourceError(f"{path}: pyulog cannot read it as a PX4 ULog "
                                 f"({type(exc).__name__}: {exc})") from None
    sb = StateBuilder()
    sb.params.update(servo_params(dict(ulog.initial_parameters)))
    events: list[tuple[int, int, int, Any]] = []  # (µs, order, row, dataset)
    order = {name: k for k, name in enumerate(TOPICS)}
    for d in ulog.data_list:
        if d.name not in order or (d.name == "actuator_outputs" and d.multi_id != 0):
            continue
        stamps = np.asarray(d.data["timestamp"], dtype=np.int64)
        report.messages += stamps.size
        events += [(int(t), order[d.name], k, d) for k, t in enumerate(stamps)]
    if ulog.dropouts:
        report.notes.append(f"{len(ulog.dropouts)} logging dropout(s), "
                            f"{sum(x.duration for x in ulog.dropouts)} ms in all")
    if getattr(ulog, "file_corruption", False):
        report.notes.append("pyulog found corrupt data in the file and skipped it")
    events.sort(key=lambda e: (e[0], e[1]))
    for stamp, _, k, d in events:
        _apply(sb, d.name, stamp / 1e6, {key: v[k] for key, v in d.data.items()})
    report.bytes_read = report.size
    report.conclude(sb)
    if not report.messages:
        why = ("corrupt before its first data (pyulog found damage in its definitions)"
               if getattr(ulog, "file_corruption", False) else
               f"without any of the topics {', '.join(TOPICS)}")
        raise MavlinkSourceError(f"{path}: a PX4 ULog {why}: nothing to fly")
    return AircraftLog(state_block(sb, stream), sb.params, report)


def _apply(sb: StateBuilder, topic: str, t: float, row: dict) -> None:
    if topic == "actuator_outputs":
        n = int(row.get("noutputs", N_SERVOS))
        values = [float(row.get(f"output[{i}]", 0.0)) if i < n else 0.0
                  for i in range(N_SERVOS)]
        sb.servos(t, values)
    elif topic in ("airspeed", "airspeed_validated"):
        sb.set_airspeed(float(row["indicated_airspeed_m_s"]))
    elif topic == "vehicle_air_data":
        sb.set_pressure(float(row["baro_pressure_pa"]) / 100.0,
                        float(row.get("baro_temp_celcius", math.nan)))
    elif topic == "sensor_combined":
        sb.accel(t, -float(row["accelerometer_m_s2[2]"]) / G)
    elif topic == "vehicle_attitude":
        sb.roll, sb.pitch, sb.yaw = _euler(*(float(row[f"q[{i}]"]) for i in range(4)))
    elif topic == "vehicle_status":
        sb.mode = float(row["nav_state"])
