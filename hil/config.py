"""Stand and scenario configuration from TOML: which links, which profile, which faults.

A scenario file names a profile, a run length, safety limits, faults (for an emulated stand)
and optionally a ``[stand]`` table overriding the embedded FLEA stand (``data/flea.toml``).
Every mistake is reported with the file and key it came from.
"""

from __future__ import annotations

import copy
import sys
from dataclasses import dataclass, field, fields
from importlib import resources
from pathlib import Path

from .profiles import Profile

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


class ConfigError(ValueError):
    """A configuration file that cannot describe a run; the message names file and key."""


@dataclass(frozen=True)
class SafetyLimits:
    current_limit: float = 6.0  # A, all three motors together (the 28 V supply)
    current_window: float = 0.1  # s the combined current is averaged over
    temperature_abort: float = 60.0  # °C on either housing thermocouple
    travel_limit: float = 0.048  # m from mid-stroke, either test actuator
    stall_timeout: float = 1.0  # s of stand time without new samples on a stream
    temperature_is_end: bool = False  # reaching it is the run's planned end (run to failure)


@dataclass
class Scenario:
    name: str = "run"
    seed: int = 0
    actuator: str = "faulty"  # the coupled, driven test actuator
    profile: Profile = field(default_factory=Profile)
    safety: SafetyLimits = field(default_factory=SafetyLimits)
    faults: list[dict] = field(default_factory=list)
    control_rate: float = 100.0
    stand: dict = field(default_factory=dict)
    source: str = "<embedded>"
    #: (time, actuator) pairs: the coupling moves the load to that test actuator then
    coupling: list[tuple[float, str]] = field(default_factory=list)

    @property
    def duration(self) -> float:
        return self.profile.duration


def embedded_stand() -> dict:
    text = resources.files("hil").joinpath("data/flea.toml").read_text()
    return tomllib.loads(text)


def _merge(base: dict, over: dict) -> dict:
    out = copy.deepcopy(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def _build(cls, table: dict, where: str):
    known = {f.name for f in fields(cls)}
    unknown = set(table) - known
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {sorted(unknown)}; known: {sorted(known)}")
    try:
        return cls(**table)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{where}: {exc}") from None


def scenario_from_dict(data: dict, source: str = "<dict>") -> Scenario:
    known = {"name", "seed", "actuator", "profile", "safety", "fault", "control_rate", "stand",
             "coupling"}
    unknown = set(data) - known
    if unknown:
        raise ConfigError(f"{source}: unknown key(s) {sorted(unknown)}")
    actuator = data.get("actuator", "faulty")
    if actuator not in ("nominal", "faulty"):
        raise ConfigError(f"{source}: actuator must be 'nominal' or 'faulty'")
    rate = float(data.get("control_rate", 100.0))
    if not 10.0 <= rate <= 1000.0:
        raise ConfigError(f"{source}: control_rate must be 10 … 1000 Hz")
    stand = _merge(embedded_stand(), data.get("stand", {}))
    coupling = []
    for n, entry in enumerate(data.get("coupling", []), 1):
        if entry.get("actuator") not in ("nominal", "faulty") or "at" not in entry:
            raise ConfigError(f"{source} [[coupling]] {n}: give at = <s> and actuator = "
                              "'nominal' or 'faulty'")
        coupling.append((float(entry["at"]), entry["actuator"]))
    return Scenario(
        name=str(data.get("name", Path(source).stem)),
        seed=int(data.get("seed", 0)),
        actuator=actuator,
        profile=_build(Profile, data.get("profile", {}), f"{source} [profile]"),
        safety=_build(SafetyLimits, data.get("safety", {}), f"{source} [safety]"),
        faults=list(data.get("fault", [])),
        control_rate=rate,
        stand=stand,
        source=source,
        coupling=sorted(coupling),
    )


def load_scenario(name_or_path: str | Path) -> Scenario:
    """A scenario file by path, or a shipped one by name (``demo``, ``sine_60s``, …)."""
    path = Path(name_or_path)
    if path.suffix == ".toml" and path.exists():
        text, source = path.read_text(), str(path)
    else:
        ref = resources.files("hil").joinpath(f"data/scenarios/{name_or_path}.toml")
        if not ref.is_file():
            raise ConfigError(f"no scenario {name_or_path!r}: give a .toml file or one of "
                              f"{shipped_scenarios()}")
        text, source = ref.read_text(), f"{name_or_path} (shipped)"
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{source}: not valid TOML: {exc}") from None
    return scenario_from_dict(data, source)


def shipped_scenarios() -> list[str]:
    folder = resources.files("hil").joinpath("data/scenarios")
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))
