"""Fault injection: what goes wrong, when, and how badly — scheduled from a scenario file.

Component faults act on the physics (a jam adds friction at the nut, a spall adds impulses at
the ball-pass rate, a motor failure diverts the current to a sink so no torque is made).
Sensor faults act only on one sensor's reading: bias, drift, scaling, dead (reads zero) and
stuck (holds the value it had at onset). Each has an onset time and a magnitude; jams and
spalls may grow linearly from their onset.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

COMPONENT_KINDS = ("jam", "spall", "motor_failure")
SENSOR_KINDS = ("bias", "drift", "scaling", "dead", "stuck")
ACTUATORS = ("nominal", "faulty", "load")
#: Every sensor channel of the stand (the paper's Table 2), by the name the plant gives it.
SENSORS = (
    "load_cell",
    "accel_nominal", "accel_faulty",
    "tc_nut_nominal", "tc_housing_nominal", "tc_nut_faulty", "tc_housing_faulty",
    "encoder_nominal", "encoder_faulty", "encoder_load",
    "current_nominal", "current_faulty", "current_load",
)


@dataclass(frozen=True)
class ComponentFault:
    """A component fault: kind, actuator, onset, magnitude and growth."""
    kind: str
    actuator: str
    onset: float
    magnitude: float = 1.0
    growth: float = 0.0  # fraction of magnitude per second after onset

    def level(self, t: float) -> float:
        """Severity at time ``t`` (0 before onset)."""
        if t < self.onset:
            return 0.0
        return self.magnitude * (1.0 + self.growth * (t - self.onset))


@dataclass
class SensorFault:
    """A sensor fault: kind, sensor, onset and magnitude."""
    kind: str
    sensor: str
    onset: float
    magnitude: float = 0.0
    _stuck: float | None = None

    def apply(self, t: float, value: float) -> float:
        """The reading ``value`` at time ``t`` as the fault leaves it."""
        if t < self.onset:
            return value
        kind = self.kind
        if kind == "bias":
            return value + self.magnitude
        if kind == "drift":
            return value + self.magnitude * (t - self.onset)
        if kind == "scaling":
            return value * (1.0 + self.magnitude)
        if kind == "dead":
            return 0.0
        if self._stuck is None:
            self._stuck = value
        return self._stuck

    def apply_block(self, t: np.ndarray, values: np.ndarray) -> np.ndarray:
        """Vectorised :meth:`apply` over one block of samples (times ascending)."""
        after = t >= self.onset
        if not after.any():
            return values
        out = values.copy()
        kind = self.kind
        if kind == "bias":
            out[after] += self.magnitude
        elif kind == "drift":
            out[after] += self.magnitude * (t[after] - self.onset)
        elif kind == "scaling":
            out[after] *= 1.0 + self.magnitude
        elif kind == "dead":
            out[after] = 0.0
        else:
            if self._stuck is None:
                self._stuck = float(values[np.argmax(after)])
            out[after] = self._stuck
        return out


@dataclass
class FaultSchedule:
    """A run's component and sensor faults."""
    component: list[ComponentFault]
    sensor: list[SensorFault]

    @classmethod
    def empty(cls) -> FaultSchedule:
        """No faults."""
        return cls([], [])

    @classmethod
    def from_table(cls, entries: list[dict]) -> FaultSchedule:
        """Build from a scenario's ``[[fault]]`` tables; every error names the entry."""
        component: list[ComponentFault] = []
        sensor: list[SensorFault] = []
        for n, entry in enumerate(entries, 1):
            kind = entry.get("kind")
            onset = float(entry.get("onset", 0.0))
            if not math.isfinite(onset) or onset < 0:
                raise ValueError(f"fault {n}: onset must be a time ≥ 0 s")
            if kind in COMPONENT_KINDS:
                actuator = entry.get("actuator", "faulty")
                if actuator not in ACTUATORS:
                    raise ValueError(f"fault {n}: actuator must be one of {ACTUATORS}")
                component.append(ComponentFault(kind, actuator, onset,
                                                float(entry.get("magnitude", 1.0)),
                                                float(entry.get("growth", 0.0))))
            elif kind in SENSOR_KINDS:
                name = entry.get("sensor")
                if name not in SENSORS:
                    raise ValueError(f"fault {n}: sensor must be one of {SENSORS}")
                sensor.append(SensorFault(kind, name, onset, float(entry.get("magnitude", 0.0))))
            else:
                raise ValueError(
                    f"fault {n}: kind {kind!r} is not one of {COMPONENT_KINDS + SENSOR_KINDS}"
                )
        return cls(component, sensor)

    def on(self, kind: str, actuator: str) -> list[ComponentFault]:
        """The component faults of ``kind`` on ``actuator``."""
        return [f for f in self.component if f.kind == kind and f.actuator == actuator]

    def for_sensor(self, name: str) -> list[SensorFault]:
        """The faults on the sensor ``name``."""
        return [f for f in self.sensor if f.sensor == name]
