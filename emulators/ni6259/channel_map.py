"""Which plant sensor is wired to which physical channel, and through what transfer function."""

from __future__ import annotations

import sys
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
from numba import njit

from drivers.ni6259 import thermocouple
from drivers.numba_cache import depends_on

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

depends_on(__file__, thermocouple)

#: Transfer functions, as the compiled scan knows them.
TRANSFERS = ("linear", "thermocouple_t")
LINEAR, THERMOCOUPLE_T = range(len(TRANSFERS))


@dataclass(frozen=True)
class Wire:
    """One wire from a sensor to an analog input, through its transfer."""
    physical: int  # ai index
    sensor: str
    transfer: str
    gain: float = 1.0
    offset: float = 0.0
    cold_junction: float = 25.0


class Transfers:
    """The wires of one channel list, laid out for :func:`scan_codes`.

    ``linear``: volts = gain · value + offset (amplifiers, conditioner boards);
    ``thermocouple_t``: volts = E(T) − E(T_cjc), the EMF of a type T pair whose cold
    junction sits at the terminal block's temperature.
    """

    def __init__(self, wires: list[Wire]) -> None:
        for w in wires:
            if w.transfer not in TRANSFERS:
                raise ValueError(f"unknown transfer {w.transfer!r}")
        self.kinds = np.array([TRANSFERS.index(w.transfer) for w in wires], dtype=np.int64)
        self.gains = np.array([w.gain for w in wires])
        self.offsets = np.array([w.offset for w in wires])
        self.junctions = np.array([thermocouple.cold_junction_emf(w.cold_junction)
                                   for w in wires])
        self.table_t, self.table_e = thermocouple.emf_table()
        #: what each wire keeps of the rack's pickup: a thermocouple input a fraction of it
        self.thermocouple = self.kinds != TRANSFERS.index("linear")


@njit(cache=True)
def scan_codes(readings, kinds, gains, offsets, junctions, table_t, table_e, columns, volts,
               codes_per_volt, codes, pickup, pickup_gains) -> None:
    """One scan: each wire's reading through its transfer, then ADC codes.

    Each wire's ``readings`` row goes through its transfer into ``volts[:, column]`` (the unwired
    columns already hold their noise), plus ``pickup_gains[k]·pickup`` (the rack's interference;
    ``pickup`` empty: none), then every channel's volts into ADC codes (rounded to nearest, clipped
    to the 16-bit range) in ``codes``.
    """
    n = volts.shape[0]
    picked = pickup.size > 0
    for k in range(kinds.size):
        col = columns[k]
        if kinds[k] == LINEAR:
            for i in range(n):
                volts[i, col] = gains[k] * readings[k, i] + offsets[k]
        else:
            emf = np.interp(readings[k], table_t, table_e)
            for i in range(n):
                volts[i, col] = emf[i] - junctions[k]
        if picked:
            for i in range(n):
                volts[i, col] += pickup_gains[k] * pickup[i]
    for i in range(n):
        for j in range(volts.shape[1]):
            code = np.rint(volts[i, j] * codes_per_volt[j])
            codes[i, j] = max(-32768.0, min(32767.0, code))


@dataclass(frozen=True)
class CardWiring:
    """One card's wiring: device, CAN id, wires and the noise on unwired inputs."""
    device: str
    can_id: int
    wires: dict[int, Wire]
    unwired_noise: float
    transfer_period: float = 0.01  # s of samples the card gathers before it sends them


def load_channel_map(path: str | Path | None = None) -> dict[str, CardWiring]:
    """The cards' wiring (``data/channel_map.toml`` or the file at ``path``)."""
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
