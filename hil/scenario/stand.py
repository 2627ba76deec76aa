"""The stand configuration as frozen typed objects, built once from a validated stand file.

A stand file (``hil/data/flea.toml``, or a scenario's ``[stand]`` over it) is checked key by
key by :mod:`hil.scenario.validation` against :data:`~hil.scenario.validation.STAND`; what
comes out is a :class:`StandConfig`, which the bridge, the reasoning and the reports read by
attribute. Frozen: a campaign that runs a scenario on another stand makes a new configuration
(:func:`dataclasses.replace`) instead of changing the one another run may hold, and a typo in
a key is an AttributeError at the line that makes it, not a ``KeyError`` in mid-run.

:meth:`StandConfig.as_dict` gives the stand file's table back (a recording keeps it as a file
property; an emulated stand's own process is started from it); :meth:`StandConfig.from_dict`
reads it, laying a recording made before a key existed over the shipped stand.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, fields, replace
from typing import Any

#: The test actuators and the three roles the controller's axes play.
TEST_ACTUATORS = ("nominal", "faulty")


@dataclass(frozen=True)
class Links:
    """Where the controller and the cards are: addresses, or ``emulated``."""

    galil: str
    daq: str
    start_timeout: float = 120.0  # s an emulated stand's own process may take to come up
    environment: str = "clean"  # the emulated stand's surroundings

    @property
    def emulated(self) -> bool:
        """Whether both links are the emulators (the validation refuses one of each)."""
        return self.galil == "emulated" and self.daq == "emulated"


@dataclass(frozen=True)
class Axes:
    """The controller's axis letter of each actuator."""

    nominal: str
    faulty: str
    load: str

    def of(self, role: str) -> str:
        """The axis of ``role`` (``nominal``, ``faulty`` or ``load``)."""
        return {"nominal": self.nominal, "faulty": self.faulty, "load": self.load}[role]

    def role_of(self, axis: str) -> str | None:
        """The role whose axis is ``axis`` (None: no actuator's)."""
        return next((r for r in ("nominal", "faulty", "load") if self.of(r) == axis), None)


@dataclass(frozen=True)
class CouplingOutputs:
    """The digital output that couples the load to each test actuator."""

    nominal: int
    faulty: int

    def of(self, actuator: str) -> int:
        """The output of test actuator ``actuator``."""
        return {"nominal": self.nominal, "faulty": self.faulty}[actuator]


@dataclass(frozen=True)
class Scales:
    """Counts, volts and newtons: what turns the links' numbers into the stand's units."""

    counts_per_metre: float
    stroke: float  # m
    load_volts_per_newton: float  # OF volts per newton at the nut, driving the load
    load_cell_volts_per_newton: float
    current_monitor_volts_per_amp: float
    load_range: float  # N
    load_screw_efficiency: float = 1.0  # back-driven, the load screw needs η² of the torque
    load_friction: float = 0.0  # N: the load actuator's Coulomb friction


@dataclass(frozen=True)
class TorqueLimit:
    """The controller's continuous torque limits (A): the driven test axis and the load."""

    test: float
    load: float


@dataclass(frozen=True)
class GalilSettings:
    """The controller's settings for a run: servo, profiler, data record, watchdog, limits."""

    gains: str
    profiler: str
    data_record_samples: int
    error_limit: int = 16384
    watchdog_ms: float = 100.0
    torque_limit: TorqueLimit | None = None
    amplifier_amps_per_volt: float = 1.0


@dataclass(frozen=True)
class RecordingSettings:
    """What a run records and how: the free-space floor and the data-collection policy."""

    min_free_mb: float = 32.0
    policy: str = "full"
    snapshot_seconds: float = 1.0
    snapshot_interval: float = 60.0
    pre_trigger_seconds: float = 2.0
    triggered_seconds: float = 20.0
    #: fault → the 20 kHz channels it calls for (``{actuator}`` is the watched one)
    relevant: Mapping[str, tuple[str, ...]] = field(default_factory=dict)


@dataclass(frozen=True)
class LowRateCard:
    """Dev1 at 1 kHz: the load cell and the thermocouples."""

    device: str
    rate: float
    load_cell: str
    thermocouples: Mapping[str, str]  # channel name → physical input
    cold_junction: float


@dataclass(frozen=True)
class HighRateCard:
    """Dev2 at 20 kHz: the accelerometers."""

    device: str
    rate: float
    accelerometers: Mapping[str, str]  # channel name → physical input
    accelerometer_range: float  # V
    accelerometer_volts_per_g: float


@dataclass(frozen=True)
class DaqCards:
    """Both cards."""

    low: LowRateCard
    high: HighRateCard


@dataclass(frozen=True)
class ActuatorRating:
    """A test actuator's datasheet figures: what its 100 % duty region is drawn from."""

    lead: float  # m per screw revolution
    efficiency: float  # ball screw, either way
    inertia: float  # kg·m², rotor and screw
    viscous: float  # N·m·s/rad
    coulomb: float  # N·m
    torque_constant: float  # N·m/A
    resistance: float  # Ω at 25 °C
    resistance_tempco: float  # 1/K
    insulation_temperature: float  # °C the winding is rated to
    continuous_current: float  # A at 100 % duty: the winding at its insulation's limit
    bus_voltage: float  # V


@dataclass(frozen=True)
class StandConfig:
    """One stand: its links, wiring, scales and the controller's and recording's settings."""

    links: Links
    axes: Axes
    coupling_outputs: CouplingOutputs
    scales: Scales
    galil: GalilSettings
    recording: RecordingSettings
    daq: DaqCards
    actuator: ActuatorRating | None = None  # None: a stand file without the datasheet
    schema: int = 1

    @classmethod
    def from_dict(cls, table: Mapping[str, Any],
                  base: Mapping[str, Any] | None = None) -> StandConfig:
        """The configuration of a stand file's table, laid over ``base`` where given.

        A validated table has every key the objects need; ``base`` (the shipped stand) fills
        what a recording made before a key existed does not carry.
        """
        data = merge_tables(base, table) if base is not None else dict(table)
        galil = dict(data["galil"])
        limit = galil.pop("torque_limit", None)
        recording = dict(data.get("recording", {}))
        relevant = {k: tuple(v) for k, v in recording.pop("relevant", {}).items()}
        daq = data["daq"]
        return cls(
            links=Links(**_known(Links, data["links"])),
            axes=Axes(**_known(Axes, data["axes"])),
            coupling_outputs=CouplingOutputs(**_known(CouplingOutputs, data["coupling_outputs"])),
            scales=Scales(**_known(Scales, data["scales"])),
            galil=GalilSettings(**_known(GalilSettings, galil),
                                torque_limit=TorqueLimit(**limit) if limit else None),
            recording=RecordingSettings(**_known(RecordingSettings, recording),
                                        relevant=relevant),
            daq=DaqCards(LowRateCard(**{**_known(LowRateCard, daq["low"]),
                                        "thermocouples": dict(daq["low"]["thermocouples"])}),
                         HighRateCard(**{**_known(HighRateCard, daq["high"]),
                                         "accelerometers": dict(daq["high"]["accelerometers"])})),
            actuator=(ActuatorRating(**_known(ActuatorRating, data["actuator"]))
                      if data.get("actuator") else None),
            schema=int(data.get("schema", 1)))

    def as_dict(self) -> dict[str, Any]:
        """The stand file's table (what :meth:`from_dict` reads back)."""
        out = asdict(self)
        if out["galil"]["torque_limit"] is None:
            del out["galil"]["torque_limit"]
        out["recording"]["relevant"] = {k: list(v) for k, v in self.recording.relevant.items()}
        if out["actuator"] is None:
            del out["actuator"]
        return out

    def with_environment(self, environment: str) -> StandConfig:
        """The same stand in another emulated ``environment``."""
        return replace(self, links=replace(self.links, environment=environment))


def _known(cls: type, table: Mapping[str, Any]) -> dict[str, Any]:
    """The keys of ``table`` that are plain fields of ``cls``, a float field's value a float.

    The torque limit and the relevant channels are built as objects of their own; TOML writes
    ``rate = 1000`` as an integer, which a float field holds as 1000.0.
    """
    kinds = {f.name: f.type for f in fields(cls)}
    return {k: float(v) if kinds[k] == "float" else v for k, v in table.items()
            if k in kinds and k not in ("torque_limit", "relevant")}


def merge_tables(base: Mapping[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    """``over`` laid over ``base``, table by table; neither is changed."""
    out = copy.deepcopy(dict(base))
    for k, v in over.items():
        nested = isinstance(v, Mapping) and isinstance(out.get(k), Mapping)
        out[k] = merge_tables(out[k], v) if nested else copy.deepcopy(v)
    return out
