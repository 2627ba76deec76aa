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
    """One actuator's parameters: screw, motor, thermal and limits."""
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
    """The load coupling: stiffness, damping and the outputs that engage it."""
    stiffness: float
    damping: float
    nominal_output: int
    faulty_output: int


@dataclass(frozen=True)
class VibrationParameters:
    """The nut's vibration: ball pass, gain, noise and the spall's impulse."""
    balls_per_turn: float
    gain: float
    noise: float
    spall_impulse: float
    spall_decay: float
    resonance: float
    #: N of friction at the nut per unit spall magnitude: the balls rolling over the pit
    spall_friction: float = 0.0
    #: jam magnitude at which half the ball train has stopped recirculating and skids
    jam_half: float = 0.05
    #: vibration energy of a skidding ball against a rolling one's
    skid_energy: float = 0.25


@dataclass(frozen=True)
class NoiseParameters:
    """The sensors' noise levels."""
    load_cell: float
    thermocouple: float
    current: float


@dataclass(frozen=True)
class EnvironmentParameters:
    """What a real stand adds to the clean physics.

    The paper's first challenge (Sec. I) is realism, a lab or an airframe shaking, humming and
    warming the sensors. Every figure is zero on the clean stand; ``environments/realistic.toml``
    sets them.
    """

    #: K, amplitude of the room's (or bay's) temperature cycle about ``ambient_temperature``
    ambient_swing: float = 0.0
    #: s, its period (an HVAC cycle)
    ambient_period: float = 1800.0
    #: m, free play of the coupling and the screw (the load sees nothing inside it)
    backlash: float = 0.0
    #: N, amplitude of each acceleration-load tone on the load path
    load_disturbance: float = 0.0
    #: Hz, the tones of the structure's response that carry it
    load_disturbance_hz: tuple[float, ...] = (1.7, 4.3, 11.0)
    #: g rms, broadband structure-borne vibration at the nut accelerometers
    structure_vibration: float = 0.0
    #: g, amplitude of each structure tone (pumps, fans, rotor harmonics) at the accelerometers
    structure_tone: float = 0.0
    #: Hz, those tones
    structure_tone_hz: tuple[float, ...] = (29.0, 117.0, 400.0)
    #: V, mains pickup on an analog line (fundamental) and its third harmonic
    mains: float = 0.0
    mains_harmonic: float = 0.0
    #: Hz, the mains frequency (60 Hz where the FLEA is, at NASA Ames)
    mains_hz: float = 60.0
    #: V, pickup from the PWM amplifiers' switching, at ``switching_hz`` (aliased by the
    #: card's sampling, as on the real card, which has no anti-alias filter)
    switching: float = 0.0
    switching_hz: float = 16000.0
    #: V and 1/s: single-sample spikes (relays, contactors) on every analog line
    spike: float = 0.0
    spike_rate: float = 0.0
    #: what a thermocouple input keeps of that pickup: microvolt signals on a shielded,
    #: differential and filtered input reject most of what a volt-level line takes
    thermocouple_pickup: float = 0.0

    @property
    def clean(self) -> bool:
        """Whether every disturbance is off."""
        return self == EnvironmentParameters()


#: the environments shipped with the stand, by name (``clean`` has none of it)
ENVIRONMENTS = ("clean", "realistic")


def load_environment(name_or_path: str | Path | None) -> EnvironmentParameters:
    """An environment by name (``clean``, ``realistic``) or from a TOML file.

    From the file's ``[environment]`` table; unknown keys are refused with their names.
    """
    if name_or_path in (None, "clean"):
        return EnvironmentParameters()
    if name_or_path in ENVIRONMENTS:
        ref = resources.files("emulators.plant").joinpath(f"data/environments/{name_or_path}.toml")
        table = tomllib.loads(ref.read_text())["environment"]
    else:
        table = tomllib.loads(Path(name_or_path).read_text()).get("environment", {})
    names = {f.name for f in fields(EnvironmentParameters)}
    unknown = sorted(set(table) - names)
    if unknown:
        raise ValueError(f"environment {name_or_path}: unknown keys {unknown}")
    values = {k: tuple(float(x) for x in v) if isinstance(v, list) else float(v)
              for k, v in table.items()}
    return EnvironmentParameters(**values)


@dataclass(frozen=True)
class StandParameters:
    """The whole stand's parameters."""
    ambient_temperature: float
    bus_voltage: float
    nominal: ActuatorParameters
    faulty: ActuatorParameters
    load: ActuatorParameters
    coupling: CouplingParameters
    vibration: VibrationParameters
    noise: NoiseParameters
    environment: EnvironmentParameters = EnvironmentParameters()


def _build(cls, table: dict):
    names = {f.name for f in fields(cls)}
    missing = names - table.keys()
    if missing:
        raise ValueError(f"{cls.__name__}: missing {sorted(missing)}")
    return cls(**{k: table[k] for k in names})


def load_parameters(path: str | Path | None = None, seed: int | None = 0,
                    environment: str | Path | None = None) -> StandParameters:
    """Read the stand TOML (the shipped FLEA stand by default); spread the articles by seed.

    ``seed=None`` gives the design values exactly (every article identical).
    ``environment``: see :func:`load_environment` (None: the clean stand).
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
        environment=load_environment(environment),
    )


def load_jam(path: str | Path | None = None) -> dict[str, float]:
    """The jam friction law's constants (``[jam]`` of the stand TOML)."""
    if path is None:
        text = resources.files("emulators.plant").joinpath("data/flea_stand.toml").read_text()
    else:
        text = Path(path).read_text()
    return {k: float(v) for k, v in tomllib.loads(text)["jam"].items()}
