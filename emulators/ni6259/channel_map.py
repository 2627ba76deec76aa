"""Which plant sensor is wired to which physical channel, and through what transfer function."""

from __future__ import annotations

import sys
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from drivers.ni6259 import thermocouple

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


@dataclass(frozen=True)
class Wire:
    physical: int  # ai index
    sensor: str
    transfer: str
    gain: float = 1.0
    offset: float = 0.0
    cold_junction: float = 25.0

    def volts(self, value: np.ndarray) -> np.ndarray:
        if self.transfer == "linear":
            return self.gain * value + self.offset
        if self.transfer == "thermocouple_t":
            return thermocouple.measured_volts(value, self.cold_junction)
        raise ValueError(f"unknown transfer {self.transfer!r}")


def volts_of(wires: list[Wire], readings: list[np.ndarray]) -> np.ndarray:
    """Each wire's volts for its readings, as (samples, wires); one scan of a card.

    Thermocouple pairs go through one EMF table look-up for all of them: a 1 kHz card scans
    ten samples at a time, where a look-up per pair cost more than the arithmetic.
    """
    out = np.empty((readings[0].size if readings else 0, len(wires)))
    pairs = [k for k, w in enumerate(wires) if w.transfer == "thermocouple_t"]
    for k, wire in enumerate(wires):
        if wire.transfer != "thermocouple_t":
            out[:, k] = wire.volts(readings[k])
    if pairs:
        out[:, pairs] = thermocouple.measured_volts_rows(
            np.array([readings[k] for k in pairs]), [wires[k].cold_junction for k in pairs]).T
    return out


@dataclass(frozen=True)
class CardWiring:
    device: str
    can_id: int
    wires: dict[int, Wire]
    unwired_noise: float
    transfer_period: float = 0.01  # s of samples the card gathers before it sends them


def load_channel_map(path: str | Path | None = None) -> dict[str, CardWiring]:
    if path is None:
        text = resources.files("emulators.ni6259").joinpath("data/channel_map.toml").read_text()
    else:
        text = Path(path).read_text()
    data = tomllib.loads(text)
    if data.get("schema") != 1:
        raise ValueError("channel map: unknown schema (expected schema = 1)")
    cards = {}
    for device, table in data.items():
        if not isinstance(table, dict):
            continue
        wires = {}
        for entry in table.get("channel", []):
            physical = entry["physical"]
            if not physical.startswith("ai") or not physical[2:].isdigit():
                raise ValueError(f"{device}: bad physical channel {physical!r}")
            index = int(physical[2:])
            wires[index] = Wire(index, entry["sensor"], entry["transfer"],
                                float(entry.get("gain", 1.0)), float(entry.get("offset", 0.0)),
                                float(entry.get("cold_junction", 25.0)))
        cards[device] = CardWiring(device, int(table["can_id"]), wires,
                                   float(table.get("unwired_noise", 0.001)),
                                   float(table.get("transfer_period", 0.01)))
    return cards
