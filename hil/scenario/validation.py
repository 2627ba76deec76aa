"""Every mistake in a scenario or stand file found before anything is sent to a stand.

Why a schema of our own (the standard library's checks over plain tables) rather than a
validation library: the rules that matter here are the stand's — an amplitude against the
travel limit, a load against the load cell's ±10 V and the load axis's torque command, an
abort temperature against the motor's failure at about 85 °C, a command string against the
controller's 80-character line — and each is a line of Python next to the figure it guards;
a library would add a dependency and still leave all of them to write.

Every problem is reported, not just the first, as ``FILE: key: what is wrong`` with a
did-you-mean for misspelt keys; types are strict (``true`` is not a number, ``1.5`` is not a
count) and NaN or infinity is never a value.
"""

from __future__ import annotations

import difflib
import math
import re
from collections.abc import Callable
from dataclasses import dataclass, field

#: The DMC-4030's axes and digital outputs.
GALIL_AXES = ("A", "B", "C")
GALIL_OUTPUTS = range(1, 9)
#: The controller's command line buffer (DMC-40x0: 80 characters).
MAX_LINE = 80
#: NI-6259 input ranges (±V) and its aggregate sample rate.
AI_RANGES = (0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0)
MAX_AGGREGATE_RATE = 1.0e6
#: The paper's motors failed with the housing at about this temperature ...
MOTOR_FAILURE_C = 85.0
#: ... and every article of the emulated stand's spread has failed below this one: an abort
#: past it never acts. A run to failure sets its abort between the two, as a backstop.
MAX_ABORT_C = 100.0
#: Three amplifiers of 10 A each: a current trip above their sum could never act.
AMPLIFIERS_A = 30.0
#: The load axis's torque command (OF) is clamped to ±9.99 V; the load cell reads ±10 V.
OF_LIMIT_V = 9.99
LOAD_CELL_RANGE_V = 10.0
_AI = re.compile(r"^ai([0-9]|[12][0-9]|3[01])$")


class Problems:
    """The list of what is wrong, each ``key: text``; raised as one ConfigError at the end."""

    def __init__(self, source: str) -> None:
        self.source = source
        self.items: list[str] = []

    def add(self, key: str, text: str) -> None:
        """Note a problem with ``key``."""
        self.items.append(f"{self.source}: {key}: {text}")

    def __bool__(self) -> bool:
        return bool(self.items)


@dataclass(frozen=True)
class Value:
    """One leaf: its type, its bounds or choices, and whether it must be given."""

    kind: type  # float, int, str or bool
    lo: float | None = None
    hi: float | None = None
    choices: tuple | None = None
    check: Callable[[object], str | None] | None = None  # extra rule: None or what is wrong
    open_lo: bool = False  # lo itself is not allowed

    def problem(self, value: object) -> str | None:
        """What is wrong with ``value`` (None: nothing)."""
        kind = self.kind
        if kind is float:
            if isinstance(value, bool) or not isinstance(value, int | float):
                return f"must be a number, not {_show(value)}"
            if not math.isfinite(value):
                return f"must be a finite number, not {value}"
        elif kind is int:
            if isinstance(value, bool) or not isinstance(value, int):
                return f"must be a whole number, not {_show(value)}"
        elif not isinstance(value, kind):
            return f"must be {'true or false' if kind is bool else 'a string'}, not {_show(value)}"
        if self.choices is not None and value not in self.choices:
            return f"{_show(value)} is not one of {', '.join(map(_show, self.choices))}"
        if self.lo is not None and self.open_lo and value <= self.lo:
            return f"{value} must be above {self.lo:g}"
        if self.lo is not None and value < self.lo:
            return f"{value} is below the minimum {self.lo:g}"
        if self.hi is not None and value > self.hi:
            return f"{value} is above the maximum {self.hi:g}"
        return self.check(value) if self.check is not None else None


@dataclass(frozen=True)
class Table:
    """A table of known keys; ``free`` tables map any name to ``free`` values."""

    keys: dict[str, Value | Table | Array] = field(default_factory=dict)
    required: tuple[str, ...] = ()
    free: Value | None = None


@dataclass(frozen=True)
class Array:
    """An array of tables (``[[fault]]``)."""

    item: Table


def check(data: object, schema: Table, key: str, problems: Problems) -> None:
    """Walk ``data`` against ``schema``; every problem goes to ``problems``."""
    if not isinstance(data, dict):
        problems.add(key or "(top)", f"must be a table, not {_show(data)}")
        return
    for name in schema.required:
        if name not in data:
            problems.add(_join(key, name), "is missing")
    for name, value in data.items():
        where = _join(key, name)
        spec = schema.keys.get(name, schema.free)
        if spec is None:
            near = difflib.get_close_matches(name, list(schema.keys), n=1, cutoff=0.7)
            hint = f"; did you mean {near[0]!r}?" if near else (
                f"; known: {', '.join(sorted(schema.keys))}")
            problems.add(where, f"unknown key{hint}")
        elif isinstance(spec, Table):
            check(value, spec, where, problems)
        elif isinstance(spec, Array):
            if not isinstance(value, list):
                problems.add(where, "must be an array of tables ([[…]])")
                continue
            for n, item in enumerate(value, 1):
                check(item, spec.item, f"{where}[{n}]", problems)
        else:
            text = spec.problem(value)
            if text:
                problems.add(where, text)


def _join(key: str, name: str) -> str:
    return f"{key}.{name}" if key else name


def _show(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list):
        return "an array"
    return repr(value)


def _command_line(value: object) -> str | None:
    text = str(value)
    if len(text) > MAX_LINE:
        return f"is {len(text)} characters; the controller's line holds {MAX_LINE}"
    if not text.isascii() or "\r" in text or "\n" in text or "\\" in text:
        return "must be one ASCII command line without CR, LF or backslash"
    return None


def _channel_names(value: object) -> str | None:
    """A list of channel names (``{actuator}`` stands for the watched actuator)."""
    if not value or not all(isinstance(v, str) and v for v in value):
        return f"must be a list of channel names, not {_show(value)}"
    return None


def _ai(value: object) -> str | None:
    return None if _AI.match(str(value)) else f"{value!r} is not an analog input ai0 … ai31"


def _positive(hi: float | None = None) -> Value:
    return Value(float, 0.0, hi, open_lo=True)


STAND = Table({
    "schema": Value(int, choices=(1,)),
    "links": Table({"galil": Value(str), "daq": Value(str),
                    "start_timeout": _positive(3600.0), "environment": Value(str)},
                   required=("galil", "daq")),
    "axes": Table({r: Value(str, choices=GALIL_AXES) for r in ("nominal", "faulty", "load")},
                  required=("nominal", "faulty", "load")),
    "coupling_outputs": Table({r: Value(int, choices=tuple(GALIL_OUTPUTS))
                               for r in ("nominal", "faulty")},
                              required=("nominal", "faulty")),
    "scales": Table({"counts_per_metre": _positive(), "stroke": _positive(1.0),
                     "load_volts_per_newton": _positive(),
                     "load_cell_volts_per_newton": _positive(),
                     "current_monitor_volts_per_amp": _positive(),
                     "load_range": _positive(5000.0),
                     "load_screw_efficiency": Value(float, 0.0, 1.0, open_lo=True),
                     "load_friction": Value(float, 0.0, 1000.0)},
                    required=("counts_per_metre", "stroke", "load_volts_per_newton",
                              "load_cell_volts_per_newton", "current_monitor_volts_per_amp",
                              "load_range")),
    "galil": Table({"gains": Value(str, check=_command_line),
                    "profiler": Value(str, check=_command_line),
                    "data_record_samples": Value(int, 2, 30000),
                    "error_limit": Value(int, 1, 2147483647),
                    "watchdog_ms": Value(float, 10.0, 10000.0),
                    "torque_limit": Table({"test": Value(float, 0.0, 10.0, open_lo=True),
                                           "load": Value(float, 0.0, 10.0, open_lo=True)},
                                          required=("test", "load")),
                    "amplifier_amps_per_volt": Value(float, 0.1, 10.0)},
                   required=("gains", "profiler", "data_record_samples")),
    "recording": Table({"min_free_mb": Value(float, 0.0),
                        "policy": Value(str, choices=("full", "paper")),
                        "snapshot_seconds": Value(float, 0.0, open_lo=True),
                        "snapshot_interval": Value(float, 0.0, open_lo=True),
                        "pre_trigger_seconds": Value(float, 0.0, 60.0),
                        "triggered_seconds": Value(float, 0.0, open_lo=True),
                        "relevant": Table(free=Value(list, check=_channel_names))}),
    "actuator": Table({k: _positive() for k in (
        "lead", "inertia", "torque_constant", "resistance", "continuous_current",
        "bus_voltage")} | {"efficiency": Value(float, 0.0, 1.0, open_lo=True),
                           "viscous": Value(float, 0.0), "coulomb": Value(float, 0.0),
                           "resistance_tempco": Value(float, 0.0, 0.01),
                           "insulation_temperature": Value(float, 0.0, 300.0, open_lo=True)},
                      required=("lead", "efficiency", "inertia", "viscous", "coulomb",
                                "torque_constant", "resistance", "resistance_tempco",
                                "insulation_temperature", "continuous_current",
                                "bus_voltage")),
    "daq": Table({
        "low": Table({"device": Value(str), "rate": Value(float, 1.0, MAX_AGGREGATE_RATE),
                      "load_cell": Value(str, check=_ai),
                      "thermocouples": Table(free=Value(str, check=_ai),
                                             required=("tc_housing_nominal",
                                                       "tc_housing_faulty")),
                      "cold_junction": Value(float, -40.0, 100.0)},
                     required=("device", "rate", "load_cell", "thermocouples",
                               "cold_junction")),
        "high": Table({"device": Value(str), "rate": Value(float, 1.0, MAX_AGGREGATE_RATE),
                       "accelerometers": Table(free=Value(str, check=_ai)),
                       "accelerometer_range": Value(float, choices=AI_RANGES),
                       "accelerometer_volts_per_g": _positive()},
                      required=("device", "rate", "accelerometers", "accelerometer_range",
                                "accelerometer_volts_per_g")),
    }, required=("low", "high")),
}, required=("links", "axes", "coupling_outputs", "scales", "galil", "daq"))


def profile_schema(shapes: tuple[str, ...]) -> Table:
    """The schema of a ``[profile]`` table."""
    return Table({
        "shape": Value(str, choices=shapes),
        "amplitude": Value(float, 0.0, 0.05),
        "frequency": Value(float, 0.0, 5.0, open_lo=True),
        "frequency_end": Value(float, 0.0, 5.0, open_lo=True),
        "sweep_period": _positive(),
        "motion": Value(float, 0.0),
        "cooldown": Value(float, 0.0),
        "load": Value(float),
        "duration": Value(float, 0.0, 7 * 24 * 3600.0, open_lo=True),
    }, required=("shape", "duration"))


SAFETY = Table({
    "current_limit": Value(float, 0.0, AMPLIFIERS_A, open_lo=True),
    "current_window": Value(float, 0.0, 1.0, open_lo=True),
    "temperature_abort": Value(float, 0.0, MAX_ABORT_C, open_lo=True),
    "travel_limit": _positive(),
    "stall_timeout": Value(float, 0.0, 10.0, open_lo=True),
    "temperature_is_end": Value(bool),
    "failure_is_end": Value(bool),
    "late_limit": Value(float, 0.0, 1.0, open_lo=True),
    "late_fraction": Value(float, 0.0, 1.0),
})


def fault_schema(component: tuple[str, ...], sensor: tuple[str, ...],
                 actuators: tuple[str, ...], sensors: tuple[str, ...]) -> Table:
    """The schema of a ``[[fault]]`` table."""
    return Table({
        "kind": Value(str, choices=component + sensor),
        "actuator": Value(str, choices=actuators),
        "sensor": Value(str, choices=sensors),
        "onset": Value(float, 0.0),
        "magnitude": Value(float),
        "growth": Value(float, 0.0),
    }, required=("kind",))


COUPLING = Table({"at": Value(float, 0.0), "actuator": Value(str, choices=("nominal", "faulty"))},
                 required=("at", "actuator"))


def scenario_schema(shapes: tuple[str, ...], faults: Table) -> Table:
    """The scenario file's own keys.

    ``[stand]`` is checked merged with the embedded stand, against :data:`STAND`.
    """
    return Table({
        "name": Value(str, check=lambda v: None if re.match(r"^[\w.+-]{1,64}$", str(v))
                      else "must be 1–64 letters, digits, '.', '+', '-' or '_' (it names "
                           "the recording)"),
        "seed": Value(int, 0, 2**32 - 1),
        "actuator": Value(str, choices=("nominal", "faulty")),
        "profile": profile_schema(shapes),
        "safety": SAFETY,
        "fault": Array(faults),
        "control_rate": Value(float, 10.0, 1000.0),
        "coupling": Array(COUPLING),
    }, required=("profile",))
