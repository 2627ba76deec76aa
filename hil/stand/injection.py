"""Sensor faults injected in the host's data path, for runs on real links.

The FLEA injected its sensor faults in the data-acquisition software: the sensor is healthy,
the reading the reasoning sees is not. On an emulated stand the plant injects them; on real
links this module does, on the blocks the drivers deliver, before they reach the recorder
and the reasoning. The control loop, the force loop and the safety supervisor keep the
readings as the sensors gave them: a thermocouple biased *in software* must never hide a
real overheat, nor steer a real load. Component faults (a jam, a spall, a failed motor) are
physics; on real links they are refused, not ignored.

Magnitudes are in the sensor's own units, as the plant takes them (K, A, N, g, m; drift per
second); they are carried to what the driver's block holds (°C, volts, counts) by the
stand's scales.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from drivers.streams import SampleBlock, Stream
from hil.scenario.stand import StandConfig

COMPONENT_KINDS = ("jam", "spall", "motor_failure")


@dataclass
class _Injection:
    kind: str
    sensor: str
    stream: str
    channel: str
    onset: float  # stand seconds after the run's start
    magnitude: float  # in the block's units (per second for a drift)
    held: float | None = None  # a stuck reading's value
    announced: bool = False


@dataclass
class HostInjector:
    """Applies a scenario's sensor faults to the blocks of a run on real links."""

    injections: list[_Injection] = field(default_factory=list)
    start: float | None = None  # stand time of the run's start (the first block)

    @classmethod
    def from_scenario(cls, faults: list[dict], stand: StandConfig) -> HostInjector:
        """The sensor faults of ``faults`` on the stand's wiring.

        A component fault is a ``ValueError`` (the caller refuses the scenario).
        """
        component = [f["kind"] for f in faults if f.get("kind") in COMPONENT_KINDS]
        if component:
            raise ValueError(f"{', '.join(component)}: a component fault cannot be injected "
                             "on real links (the physics is real); only sensor faults are")
        return cls([_injection(f, stand) for f in faults])

    def apply(self, block: SampleBlock, event=None) -> SampleBlock:
        """``block`` as the reasoning should see it (a new block; the original untouched).

        ``event(t, kind, text)`` is told once when each injection starts to act.
        """
        if self.start is None:
            self.start = block.t0
        mine = [j for j in self.injections if j.stream == block.stream
                and j.channel in block.channels]
        if not mine:
            return block
        t = block.times() - self.start
        data = np.array(block.data, dtype=float, copy=True)
        for j in mine:
            after = t >= j.onset
            if not after.any():
                continue
            col = block.channels.index(j.channel)
            values = data[:, col]
            if j.kind == "bias":
                values[after] += j.magnitude
            elif j.kind == "drift":
                values[after] += j.magnitude * (t[after] - j.onset)
            elif j.kind == "scaling":
                values[after] *= 1.0 + j.magnitude
            elif j.kind == "dead":
                values[after] = 0.0
            else:  # stuck: the reading it had at onset
                if j.held is None:
                    j.held = float(values[np.argmax(after)])
                values[after] = j.held
            if not j.announced:
                j.announced = True
                if event is not None:
                    event(float(block.times()[np.argmax(after)]), f"injected.{j.kind}",
                          f"{j.kind} of {j.sensor} injected in the host's data path "
                          f"({j.stream} {j.channel})")
        for j in mine:  # counts stay whole counts
            col = block.channels.index(j.channel)
            if block.units[col] == "counts":
                data[:, col] = np.round(data[:, col])
        return replace(block, data=data)


def _injection(entry: dict, stand: StandConfig) -> _Injection:
    """Where a sensor's reading is in the drivers' blocks, and the magnitude in its units."""
    sensor, kind = entry["sensor"], entry["kind"]
    scales, axes = stand.scales, stand.axes
    role = sensor.rsplit("_", 1)[-1]
    if sensor.startswith("tc_"):
        stream, channel, per_unit = Stream.DAQ_LOW, sensor, 1.0  # K on a °C reading
    elif sensor == "load_cell":
        stream, channel = Stream.DAQ_LOW, "load_cell"
        per_unit = scales.load_cell_volts_per_newton
    elif sensor.startswith("accel_"):
        stream, channel = Stream.DAQ_HIGH, sensor
        per_unit = stand.daq.high.accelerometer_volts_per_g
    elif sensor.startswith("current_"):
        stream, channel = Stream.DATA_RECORD, f"{axes.of(role)}.analog_in"
        per_unit = scales.current_monitor_volts_per_amp
    elif sensor.startswith("encoder_"):
        stream, channel = Stream.DATA_RECORD, f"{axes.of(role)}.motor_position"
        per_unit = scales.counts_per_metre
    else:
        raise ValueError(f"{sensor}: no such sensor on the stand")
    magnitude = float(entry.get("magnitude", 0.0))
    if kind in ("bias", "drift"):
        magnitude *= per_unit  # scaling is a fraction; dead and stuck take none
    return _Injection(kind, sensor, stream, channel, float(entry.get("onset", 0.0)), magnitude)
