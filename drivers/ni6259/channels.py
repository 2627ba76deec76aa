"""``task.ai_channels``: the virtual channels of a task, their properties, as nidaqmx has them.

A channel is created for a physical channel or a range of them (``Dev1/ai1:3``, ``Dev1/ai0,
Dev1/ai4``); what comes back is one channel object for all of them, as nidaqmx returns it, so
``chan.ai_max = 2.0`` sets every channel it names and reading a property that differs between
them is DAQmx's −201467. ``ai_min``/``ai_max`` are in the channel's units (volts, a custom
scale's units, or the temperature units) and choose the card's range as DAQmx coerces it.
Properties change only while the task is stopped (−200557 while it runs).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from . import frames, thermocouple
from .constants import (
    CJCSource,
    DAQmxErrors,
    TemperatureUnits,
    TerminalConfiguration,
    ThermocoupleType,
    VoltageUnits,
    member,
)
from .errors import DaqError
from .scale import Scale, find

if TYPE_CHECKING:
    from .task import Task

#: ``Dev1/ai0``, ``Dev1/ai1:4``; DAQmx also takes the terminal form with a leading slash
_PHYSICAL = re.compile(r"^/?(?P<dev>[A-Za-z][A-Za-z0-9_]*)/ai(?P<a>\d+)(?::(?P<b>\d+))?$")
#: a virtual-channel range as DAQmx flattens it: ``volt0:2``, ``Dev1/ai1:3``
_RANGE = re.compile(r"^(?P<stem>.*?)(?P<a>\d+):(?P<b>\d+)$")
_TERMINAL_WIRE = {TerminalConfiguration.RSE: 0, TerminalConfiguration.NRSE: 1,
                  TerminalConfiguration.DIFF: 2, TerminalConfiguration.DEFAULT: 0}
_WIRE_TERMINAL = (TerminalConfiguration.RSE, TerminalConfiguration.NRSE,
                  TerminalConfiguration.DIFF)
_UNIT_TEXT = {TemperatureUnits.DEG_C: "degC", TemperatureUnits.DEG_F: "degF",
              TemperatureUnits.K: "K", TemperatureUnits.DEG_R: "degR"}
#: DAQmx's UsageTypeAI for the two measurements a 6259 makes here
MEAS_VOLTAGE, MEAS_THERMOCOUPLE = 10322, 10303


def unflatten(names: str) -> list[str]:
    """``"volt0:2, Dev1/ai4"`` → ``["volt0", "volt1", "volt2", "Dev1/ai4"]`` (DAQmx's rule)."""
    out: list[str] = []
    for part in (p.strip() for p in names.split(",")):
        if not part:
            continue
        m = _RANGE.match(part)
        if m is None:
            out.append(part)
            continue
        a, b = int(m["a"]), int(m["b"])
        step = 1 if b >= a else -1
        out.extend(f"{m['stem']}{i}" for i in range(a, b + step, step))
    return out


def to_celsius(value: float, units: TemperatureUnits) -> float:
    if units == TemperatureUnits.DEG_F:
        return (value - 32.0) * 5.0 / 9.0
    if units == TemperatureUnits.K:
        return value - 273.15
    if units == TemperatureUnits.DEG_R:
        return value * 5.0 / 9.0 - 273.15
    return value


def from_celsius(values: np.ndarray, units: TemperatureUnits) -> np.ndarray:
    if units == TemperatureUnits.DEG_F:
        return values * 9.0 / 5.0 + 32.0
    if units == TemperatureUnits.K:
        return values + 273.15
    if units == TemperatureUnits.DEG_R:
        return (values + 273.15) * 9.0 / 5.0
    return values


def coerce_range(min_val: float, max_val: float, task: str) -> int:
    """The smallest 6259 range containing [min_val, max_val] volts, as DAQmx coerces it."""
    if not (math.isfinite(min_val) and math.isfinite(max_val)) or min_val >= max_val:
        raise DaqError("min_val must be below max_val", DAQmxErrors.INVALID_ATTRIBUTE_VALUE, task)
    need = max(abs(min_val), abs(max_val))
    fitting = [i for i, r in enumerate(frames.RANGES) if r >= need - 1e-12]
    if not fitting:
        raise DaqError(f"±{need:g} V is beyond the NI 6259's ±10 V inputs",
                       DAQmxErrors.INVALID_ATTRIBUTE_VALUE, task)
    return fitting[-1]


def voltage_range(min_val: float, max_val: float, scale: Scale | None, task: str) -> int:
    """The range of a voltage channel whose limits are in its units.

    Volts, or a custom scale's units, carried back to volts through the scale's reverse.
    """
    if not min_val < max_val:
        raise DaqError("min_val must be below max_val", DAQmxErrors.INVALID_ATTRIBUTE_VALUE, task)
    volts = (min_val, max_val) if scale is None else sorted(
        float(v) for v in scale.reverse([min_val, max_val]))
    return coerce_range(volts[0], volts[1], task)


def check_temperature_range(kind: str, units: TemperatureUnits, min_val: float,
                            max_val: float, task: str) -> None:
    """A thermocouple's limits must lie inside its type's table, in its units."""
    low, high = thermocouple.temperature_range(kind)
    if not low <= to_celsius(min_val, units) < to_celsius(max_val, units) <= high:
        raise DaqError(f"type {kind} covers {low:g} to {high:g} degC",
                       DAQmxErrors.INVALID_ATTRIBUTE_VALUE, task)


@dataclass
class AIChannel:
    """One virtual channel: a physical input, its range, terminals, and what it measures."""

    name: str
    device: str
    ai: int
    range_index: int
    terminal: int  # the wire's terminal code (0 RSE, 1 NRSE, 2 DIFF)
    kind: str = "voltage"  # or "thermocouple"
    cjc: float = 25.0
    min_val: float = -5.0
    max_val: float = 5.0
    thermocouple_type: str = "T"
    #: DAQmx's temperature units: readings are converted from °C on the way out
    temperature_units: TemperatureUnits = TemperatureUnits.DEG_C
    #: a custom scale (volts → its units), None for volts
    scale: Scale | None = None
    cjc_source: CJCSource = CJCSource.CONSTANT_USER_VALUE
    cjc_channel: str = ""
    task: Task | None = field(default=None, repr=False, compare=False)

    @property
    def physical_channel(self) -> str:
        """The physical channel, ``DevN/aiK``."""
        return f"{self.device}/ai{self.ai}"

    @property
    def unit(self) -> str:
        """The channel's unit: a temperature unit for thermocouples, else V or the scale's."""
        if self.kind == "thermocouple":
            return _UNIT_TEXT[self.temperature_units]
        return self.scale.scaled_units if self.scale is not None else "V"

    @property
    def span(self) -> float:
        """The input range's half span in volts."""
        return frames.RANGES[self.range_index]

    @property
    def raw_scale(self) -> float | None:
        """Volts per code when the reading is volts (a recorder keeps the codes), else None."""
        return self.span / 32768.0 if self.kind == "voltage" and self.scale is None else None

    @property
    def thermocouple_code(self) -> tuple[str, float, float] | None:
        """(type, cold junction °C, volts per code) when °C is a function of the code alone.

        That is, with a constant junction: a recorder can keep such a channel compactly and give
        back the same floats, as :func:`thermocouple.from_code` computes them.
        """
        if (self.kind != "thermocouple" or self.cjc_source == CJCSource.SCANNABLE_CHANNEL
                or self.temperature_units != TemperatureUnits.DEG_C):
            return None
        return (self.thermocouple_type, float(self.cjc), self.span / 32768.0)

    # -- nidaqmx's property names ------------------------------------------------------------

    def _check_idle(self) -> None:
        if self.task is not None and self.task._running and not self.task._implicit:
            raise DaqError("a channel property cannot change while the task runs",
                           DAQmxErrors.CANNOT_SET_PROPERTY_WHEN_TASK_RUNNING, self.task.name)
        if self.task is not None:
            self.task._check_idle()

    def _rerange(self, min_val: float, max_val: float) -> None:
        task = self.task.name if self.task is not None else ""
        if self.kind == "thermocouple":
            check_temperature_range(self.thermocouple_type, self.temperature_units, min_val,
                                    max_val, task)
        else:
            self.range_index = voltage_range(min_val, max_val, self.scale, task)
        self.min_val, self.max_val = float(min_val), float(max_val)

    @property
    def ai_max(self) -> float:
        """DAQmx's ``ai_max``: the top of the channel's range in its units."""
        return self.max_val

    @ai_max.setter
    def ai_max(self, value: float) -> None:
        self._check_idle()
        self._rerange(self.min_val, float(value))

    @property
    def ai_min(self) -> float:
        """DAQmx's ``ai_min``: the bottom of the channel's range in its units."""
        return self.min_val

    @ai_min.setter
    def ai_min(self, value: float) -> None:
        self._check_idle()
        self._rerange(float(value), self.max_val)

    @property
    def ai_rng_high(self) -> float:
        """The card's range in volts (for a thermocouple, the ±100 mV range it reads on)."""
        return self.span

    @property
    def ai_rng_low(self) -> float:
        """DAQmx's ``ai_rng_low``: the bottom of the card's input range in volts."""
        return -self.span

    @property
    def ai_term_cfg(self) -> TerminalConfiguration:
        """DAQmx's ``ai_term_cfg``: the terminal configuration."""
        return _WIRE_TERMINAL[self.terminal]

    @ai_term_cfg.setter
    def ai_term_cfg(self, value: TerminalConfiguration) -> None:
        self._check_idle()
        terminal = member(TerminalConfiguration, value)
        _check_terminal(terminal, self.device, self.ai, self.task.name if self.task else "")
        self.terminal = _TERMINAL_WIRE[terminal]

    @property
    def ai_meas_type(self) -> int:
        """DAQmx's ``ai_meas_type``: voltage or thermocouple."""
        return MEAS_THERMOCOUPLE if self.kind == "thermocouple" else MEAS_VOLTAGE

    @property
    def ai_voltage_units(self) -> VoltageUnits:
        """DAQmx's ``ai_voltage_units``: volts, or from a custom scale."""
        return VoltageUnits.VOLTS if self.scale is None else VoltageUnits.FROM_CUSTOM_SCALE

    @property
    def ai_custom_scale_name(self) -> str:
        """DAQmx's ``ai_custom_scale_name`` ("" without a scale)."""
        return "" if self.scale is None else self.scale.name

    @property
    def ai_temp_units(self) -> TemperatureUnits:
        """DAQmx's ``ai_temp_units`` of a thermocouple channel."""
        return self.temperature_units

    @property
    def ai_thrmcpl_type(self) -> ThermocoupleType:
        """DAQmx's ``ai_thrmcpl_type``."""
        return ThermocoupleType[self.thermocouple_type]

    @property
    def ai_thrmcpl_cjc_src(self) -> CJCSource:
        """DAQmx's ``ai_thrmcpl_cjc_src``: constant or a channel."""
        return self.cjc_source

    @property
    def ai_thrmcpl_cjc_val(self) -> float:
        """DAQmx's ``ai_thrmcpl_cjc_val``: the constant cold junction (°C)."""
        return self.cjc

    @ai_thrmcpl_cjc_val.setter
    def ai_thrmcpl_cjc_val(self, value: float) -> None:
        self._check_idle()
        self.cjc = float(value)

    @property
    def ai_thrmcpl_cjc_chan(self) -> str:
        """DAQmx's ``ai_thrmcpl_cjc_chan``: the channel that measures the cold junction."""
        return self.cjc_channel

    @property
    def ai_raw_samp_size(self) -> int:
        """DAQmx's ``ai_raw_samp_size``: a 6259's 16 bits."""
        return 16

    @property
    def ai_resolution(self) -> float:
        """DAQmx's ``ai_resolution``: 16 bits."""
        return 16.0


#: the properties a channel group reads from and writes to every channel it names
_PROPERTIES = {name for name, v in vars(AIChannel).items() if isinstance(v, property)}


class ChannelGroup:
    """The channel object nidaqmx returns for ``Dev1/ai1:3``: one name, several channels."""

    __slots__ = ("_channels", "name")

    def __init__(self, name: str, channels: list[AIChannel]) -> None:
        object.__setattr__(self, "name", name)
        object.__setattr__(self, "_channels", channels)

    def __repr__(self) -> str:
        return f"ChannelGroup(name={self.name!r})"

    def __len__(self) -> int:
        return len(self._channels)

    def __iter__(self):
        return iter(self._channels)

    @property
    def channel_names(self) -> list[str]:
        """The names of the channels in this group."""
        return [c.name for c in self._channels]

    def __getattr__(self, attr: str):
        if attr not in _PROPERTIES and attr not in AIChannel.__dataclass_fields__:
            raise AttributeError(attr)
        values = [getattr(c, attr) for c in self._channels]
        if any(v != values[0] for v in values[1:]):
            task = self._channels[0].task
            raise DaqError(f"{attr} differs between the channels of {self.name}",
                           DAQmxErrors.ASSOCIATED_CHANS_HAVE_CONFLICTING_PROPS,
                           task.name if task else "")
        return values[0]

    def __setattr__(self, attr: str, value) -> None:
        if attr not in _PROPERTIES:
            raise AttributeError(f"{attr} cannot be set on a channel")
        for c in self._channels:
            setattr(c, attr, value)


def _check_terminal(terminal: TerminalConfiguration, dev: str, ai: int, task: str) -> None:
    if terminal == TerminalConfiguration.PSEUDO_DIFF:
        raise DaqError("pseudo-differential is not available on an NI 6259",
                       DAQmxErrors.INVALID_ATTRIBUTE_VALUE, task)
    if terminal == TerminalConfiguration.DIFF and not (ai < 8 or 16 <= ai < 24):
        raise DaqError(f"{dev}/ai{ai} cannot be differential (pairs are ai0-7, 16-23)",
                       DAQmxErrors.INVALID_ATTRIBUTE_VALUE, task)


class AIChannelCollection:
    """``task.ai_channels``: add channels; index by int or name; iterate; len."""

    def __init__(self, task: Task) -> None:
        self._task = task
        self._channels: list[AIChannel] = []

    def __len__(self) -> int:
        return len(self._channels)

    def __iter__(self):
        return iter(self._channels)

    def __getitem__(self, key: int | str) -> AIChannel | ChannelGroup:
        if isinstance(key, str):
            return self.find(key)
        return self._channels[key]

    @property
    def channel_names(self) -> list[str]:
        """The names of the task's channels, in scan order."""
        return [c.name for c in self._channels]

    @property
    def all(self) -> ChannelGroup:
        """Every channel of the task as one object (nidaqmx's ``ai_channels.all``)."""
        return ChannelGroup(", ".join(self.channel_names), list(self._channels))

    def find(self, names: str) -> AIChannel | ChannelGroup:
        """The channel (or channels) a name list gives, as DAQmx resolves a channel string.

        Virtual names, ranges of them, or physical channels.
        """
        wanted = unflatten(names)
        found = []
        for want in wanted:
            match = [c for c in self._channels
                     if want in (c.name, c.physical_channel, "/" + c.physical_channel)]
            if not match:
                raise KeyError(want)
            found.extend(match)
        return found[0] if len(found) == 1 else ChannelGroup(names, found)

    def _expand(self, physical_channel: str) -> list[tuple[str, int]]:
        out = []
        for part in physical_channel.split(","):
            m = _PHYSICAL.match(part.strip())
            if not m:
                raise DaqError(f"invalid physical channel name {part.strip()!r}",
                               DAQmxErrors.INVALID_PHYS_CHAN_NAME, self._task.name)
            dev = m["dev"]
            if dev not in self._task._devices.devices:
                raise DaqError(f"device {dev!r} does not exist",
                               DAQmxErrors.INVALID_DEVICE_ID, self._task.name)
            a = int(m["a"])
            b = int(m["b"]) if m["b"] is not None else a
            step = 1 if b >= a else -1
            for ai in range(a, b + step, step):
                if ai > 31:
                    raise DaqError(f"{dev}/ai{ai} does not exist on an NI 6259",
                                   DAQmxErrors.PHYSICAL_CHAN_DOES_NOT_EXIST, self._task.name)
                out.append((dev, ai))
        return out

    def _add(self, physical_channel: str, name: str, make) -> AIChannel | ChannelGroup:
        self._task._check_idle()
        expanded = self._expand(physical_channel)
        devices = {d for d, _ in expanded} | {c.device for c in self._channels}
        if len(devices) > 1:
            raise DaqError("one task reads one device here", DAQmxErrors.INVALID_ATTRIBUTE_VALUE,
                           self._task.name)
        added: list[AIChannel] = []
        for k, (dev, ai) in enumerate(expanded):
            cname = name if name and len(expanded) == 1 else (
                f"{name}{k}" if name else f"{dev}/ai{ai}")
            if any(c.ai == ai for c in self._channels + added):
                raise DaqError(f"{dev}/ai{ai} is already in the task",
                               DAQmxErrors.INVALID_ATTRIBUTE_VALUE, self._task.name)
            channel = make(cname, dev, ai)
            channel.task = self._task
            added.append(channel)
        self._channels.extend(added)
        if len(added) == 1:
            return added[0]
        # DAQmx names the object as it flattens the list: the given name with a range, or
        # the physical channels as written
        return ChannelGroup(f"{name}0:{len(added) - 1}" if name else physical_channel, added)

    def add_ai_voltage_chan(self, physical_channel: str, name_to_assign_to_channel: str = "",
                            terminal_config: TerminalConfiguration = TerminalConfiguration.DEFAULT,
                            min_val: float = -5.0, max_val: float = 5.0,
                            units: VoltageUnits = VoltageUnits.VOLTS,
                            custom_scale_name: str = "") -> AIChannel | ChannelGroup:
        """Add voltage channels on the named inputs (nidaqmx's ``add_ai_voltage_chan``)."""
        task = self._task.name
        units = member(VoltageUnits, VoltageUnits.VOLTS if units is None else units)
        if units == VoltageUnits.FROM_TEDS:
            raise DaqError("the stand's sensors carry no TEDS", DAQmxErrors.INVALID_ATTRIBUTE_VALUE,
                           task)
        scale = None
        if units == VoltageUnits.FROM_CUSTOM_SCALE:
            if not custom_scale_name:
                raise DaqError("units are FROM_CUSTOM_SCALE: name the scale",
                               DAQmxErrors.CUSTOM_SCALE_DOES_NOT_EXIST, task)
            scale = find(custom_scale_name)
        elif custom_scale_name:
            raise DaqError("a custom scale needs units=FROM_CUSTOM_SCALE",
                           DAQmxErrors.UNITS_NOT_FROM_CUSTOM_SCALE, task)
        range_index = voltage_range(min_val, max_val, scale, task)
        terminal = member(TerminalConfiguration, terminal_config)

        def make(cname: str, dev: str, ai: int) -> AIChannel:
            _check_terminal(terminal, dev, ai, task)
            return AIChannel(cname, dev, ai, range_index, _TERMINAL_WIRE[terminal],
                             min_val=min_val, max_val=max_val, scale=scale)

        return self._add(physical_channel, name_to_assign_to_channel, make)

    def add_ai_thrmcpl_chan(self, physical_channel: str, name_to_assign_to_channel: str = "",
                            min_val: float = 0.0, max_val: float = 100.0, units=None,
                            thermocouple_type: ThermocoupleType = ThermocoupleType.J,
                            cjc_source: CJCSource = CJCSource.CONSTANT_USER_VALUE,
                            cjc_val: float = 25.0,
                            cjc_channel: str = "") -> AIChannel | ChannelGroup:
        """A thermocouple with a constant cold junction, or one measured by another channel.

        The other channel is one of the task's (SCANNABLE_CHANNEL — on this stand, a temperature
        sensor on a spare input read through a custom scale in °C, or a thermocouple channel). A
        6259 has no built-in cold-junction sensor (−200576).
        """
        task = self._task.name
        kind = member(ThermocoupleType, thermocouple_type).name
        units = member(TemperatureUnits, TemperatureUnits.DEG_C if units is None else units)
        source = member(CJCSource, cjc_source)
        if source == CJCSource.BUILT_IN:
            raise DaqError("an NI 6259 has no built-in cold-junction sensor: use a constant "
                           "(CONSTANT_USER_VALUE) or a channel of the task (SCANNABLE_CHANNEL)",
                           DAQmxErrors.BUILT_IN_CJC_SRC_NOT_SUPPORTED, task)
        if source == CJCSource.SCANNABLE_CHANNEL and not cjc_channel:
            raise DaqError("the cold junction is a scannable channel: name it (cjc_channel)",
                           DAQmxErrors.CJC_CHAN_NAME_MUST_BE_SET_WHEN_CJC_SRC_IS_SCANNABLE_CHAN,
                           task)
        check_temperature_range(kind, units, min_val, max_val, task)

        def make(cname: str, dev: str, ai: int) -> AIChannel:
            return AIChannel(cname, dev, ai, len(frames.RANGES) - 1, 2 if ai < 8 else 0,
                             kind="thermocouple", cjc=to_celsius(cjc_val, units),
                             min_val=min_val, max_val=max_val, thermocouple_type=kind,
                             temperature_units=units, cjc_source=source,
                             cjc_channel=cjc_channel if source == CJCSource.SCANNABLE_CHANNEL
                             else "")

        return self._add(physical_channel, name_to_assign_to_channel, make)


__all__ = ["AIChannel", "AIChannelCollection", "ChannelGroup", "coerce_range", "unflatten"]
