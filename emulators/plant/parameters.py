"""Stand parameters as data: one TOML file, with article-to-article spread drawn by seed.

The nominal and faulty test actuators are two articles of one design: each gets its own
resistance, torque constant, friction and cooling drawn around the design values, so two
seeds give two slightly different stands, as two real builds would be.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, fields, replace
from importlib import resources
from pathlib import Path

import numpy as np

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


@dataclass(frozen=True)
class ActuatorParameters:
    lead: float
    efficiency: float
    counts_per_rev: float
    inertia: float
    viscous: float
    coulomb: float
    torque_constant: float
    resistance: float
    resistance_tempco: float
    amplifier_gain: float
    current_limit: float
    stroke: float
    winding_capacity: float
    housing_capacity: float
    winding_to_housing: float
    housing_to_ambient: float
    nut_capacity: float
    nut_to_ambient: float
    insulation_temperature: float
    insulation_time: float
    insulation_doubling: float


@dataclass(frozen=True)
class CouplingParameters:
    stiffness: float
    damping: float
    nominal_output: int
    faulty_output: int


@dataclass(frozen=True)
class VibrationParameters:
    balls_per_turn: float
    gain: float
    noise: float
    spall_impulse: float
    spall_decay: float
    resonance: float
    #: N of friction at the nut per unit spall magnitude: the balls rolling over the pit
    spall_friction: float = 0.0


@dataclass(frozen=True)
class NoiseParameters:
    load_cell: float
    thermocouple: float
    current: float


@dataclass(frozen=True)
class StandParameters:
    ambient_temperature: float
    bus_voltage: float
    nominal: ActuatorParameters
    faulty: ActuatorParameters
    load: ActuatorParameters
    coupling: CouplingParameters
    vibration: VibrationParameters
    noise: NoiseParameters


def _build(cls, table: dict):
    names = {f.name for f in fields(cls)}
    missing = names - table.keys()
    if missing:
        raise ValueError(f"{cls.__name__}: missing {sorted(missing)}")
    return cls(**{k: table[k] for k in names})


def load_parameters(path: str | Path | None = None, seed: int | None = 0) -> StandParameters:
    """Read the stand TOML (the shipped FLEA stand by default); spread the articles by seed.

    ``seed=None`` gives the design values exactly (every article identical).
    """
    if path is None:
        text = resources.files("emulators.plant").joinpath("data/flea_stand.toml").read_text()
    else:
        text = Path(path).read_text()
    data = tomllib.loads(text)
    if data.get("schema") != 1:
        raise ValueError("stand parameters: unknown schema (expected schema = 1)")
    design = _build(ActuatorParameters, data["actuator"])
    load = replace(design, **data.get("load_actuator", {}))
    rng = np.random.default_rng(seed) if seed is not None else None

    def article() -> ActuatorParameters:
        if rng is None:
            return design
        spread = {k: getattr(design, k) * (1.0 + s * rng.standard_normal())
                  for k, s in data.get("spread", {}).items()}
        return replace(design, **spread)

    nominal, faulty = article(), article()
    return StandParameters(
        ambient_temperature=float(data["ambient_temperature"]),
        bus_voltage=float(data["bus_voltage"]),
        nominal=nominal,
        faulty=faulty,
        load=load,
        coupling=_build(CouplingParameters, data["coupling"]),
        vibration=_build(VibrationParameters, data["vibration"]),
        noise=_build(NoiseParameters, data["noise"]),
    )


def load_jam(path: str | Path | None = None) -> dict[str, float]:
    """The jam friction law's constants (``[jam]`` of the stand TOML)."""
    if path is None:
        text = resources.files("emulators.plant").joinpath("data/flea_stand.toml").read_text()
    else:
        text = Path(path).read_text()
    return {k: float(v) for k, v in tomllib.loads(text)["jam"].items()}
