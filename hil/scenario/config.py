"""Stand and scenario configuration from TOML: which links, which profile, which faults.

A scenario file names a profile, a run length, safety limits, faults (for an emulated stand)
and optionally a ``[stand]`` table overriding the embedded FLEA stand (``data/flea.toml``).
Every mistake is reported with the file and key it came from
(:mod:`hil.scenario.validation`), before any link is opened.
"""

from __future__ import annotations

import copy
import sys
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from hil.scenario.stand import ActuatorRating, RecordingSettings, StandConfig, merge_tables
from hil.stand.profiles import MotionProfile, Profile

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


class ConfigError(ValueError):
    """A configuration file that cannot describe a run; the message names file and key."""


@dataclass(frozen=True)
class SafetyLimits:
    """The supervisor's limits: current, temperature, travel, silence and lateness."""
    current_limit: float = 6.0  # A, all three motors together (the 28 V supply)
    current_window: float = 0.1  # s the combined current is averaged over
    temperature_abort: float = 60.0  # °C on either housing thermocouple
    travel_limit: float = 0.048  # m from mid-stroke, either test actuator
    stall_timeout: float = 1.0  # s of stand time without new samples on a stream
    temperature_is_end: bool = False  # reaching it is the run's planned end
    #: the test actuator's failure is the run's planned end (a run to failure): the motor
    #: no longer makes torque, and the controller's off-on-error stops the axis
    failure_is_end: bool = False
    late_limit: float = 0.005  # s a real-time cycle may be late (half a 100 Hz cycle)
    late_fraction: float = 0.05  # of one second's cycles that may be later than late_limit


@dataclass
class Scenario:
    """One run: its profile, faults, couplings, limits, stand and links."""
    name: str = "run"
    seed: int = 0
    actuator: str = "faulty"  # the coupled, driven test actuator
    profile: MotionProfile = field(default_factory=Profile)
    safety: SafetyLimits = field(default_factory=SafetyLimits)
    faults: list[dict] = field(default_factory=list)
    control_rate: float = 100.0
    stand: StandConfig = field(default_factory=lambda: default_stand())
    source: str = "<embedded>"
    #: (time, actuator) pairs: the coupling moves the load to that test actuator then
    coupling: list[tuple[float, str]] = field(default_factory=list)

    @property
    def duration(self) -> float:
        """Seconds the profile lasts."""
        return self.profile.duration


def embedded_stand() -> dict:
    """The shipped stand file (``data/flea.toml``) as a table."""
    text = resources.files("hil").joinpath("data/flea.toml").read_text()
    return tomllib.loads(text)


def default_stand() -> StandConfig:
    """The shipped stand as a configuration."""
    return StandConfig.from_dict(embedded_stand())


def parse_daq_link(link: str) -> dict:
    """The DAQ link schemes.

    ``can:remote:ws://…``, ``can:socketcan:can0``, ``can:virtual:NAME``, ``nidaqmx`` (a card in this
    PC) or ``nidaqmx-grpc://HOST:PORT`` (cards behind NI's gRPC Device Server, e.g. a Windows PC in
    the lab, or ``hil emulate daq --grpc``).
    """
    if link == "nidaqmx":
        return {"backend": "nidaqmx"}
    if link.startswith("nidaqmx-grpc://"):
        address = link[len("nidaqmx-grpc://"):].rstrip("/")
        host, _, port = address.rpartition(":")
        if not host or not port.isdigit():
            raise ConfigError(f"daq link {link!r}: use nidaqmx-grpc://HOST:PORT")
        return {"backend": "nidaqmx", "grpc": address}
    parts = link.split(":", 2)
    if parts[0] != "can" or len(parts) < 2:
        raise ConfigError(f"daq link {link!r}: use emulated, nidaqmx, nidaqmx-grpc://HOST:PORT "
                          "or can:<bus>:<where>")
    bus = parts[1]
    where = parts[2] if len(parts) > 2 else ""
    if bus == "remote":
        if not where.startswith(("ws://", "wss://")):
            raise ConfigError(f"daq link {link!r}: a remote bus is can:remote:ws://HOST:PORT/")
        return {"backend": "can", "bus": "remote", "url": where}
    if bus in ("virtual", "socketcan"):
        return {"backend": "can", "bus": bus, "channel": where or "can0"}
    raise ConfigError(f"daq link {link!r}: unknown bus {bus!r}")


def scenario_from_dict(data: dict, source: str = "<dict>") -> Scenario:
    """A validated scenario, or a ConfigError listing every problem as ``FILE: key: what``."""
    from emulators.plant import faults as plant_faults
    from hil.scenario import validation as v
    from hil.stand.profiles import SHAPES

    problems = v.Problems(source)
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: a scenario is a table")
    own = {k: val for k, val in data.items() if k != "stand"}
    fault_table = v.fault_schema(plant_faults.COMPONENT_KINDS, plant_faults.SENSOR_KINDS,
                                 plant_faults.ACTUATORS, plant_faults.SENSORS)
    v.check(own, v.scenario_schema(SHAPES, fault_table), "", problems)
    over = data.get("stand", {})
    if not isinstance(over, dict):
        problems.add("stand", "must be a table")
        over = {}
    stand = merge_tables(embedded_stand(), over)
    v.check(stand, v.STAND, "stand", problems)
    if problems:
        raise ConfigError("\n".join(problems.items))
    profile = Profile(**data["profile"])
    safety = SafetyLimits(**data.get("safety", {}))
    _cross_checks(data, stand, profile, safety, problems)
    if problems:
        raise ConfigError("\n".join(problems.items))
    return Scenario(
        name=str(data.get("name", _safe_name(Path(source).stem))),
        seed=int(data.get("seed", 0)),
        actuator=data.get("actuator", "faulty"),
        profile=profile,
        safety=safety,
        faults=list(data.get("fault", [])),
        control_rate=float(data.get("control_rate", 100.0)),
        stand=StandConfig.from_dict(stand),
        source=source,
        coupling=sorted((float(c["at"]), c["actuator"]) for c in data.get("coupling", [])),
    )


def _safe_name(stem: str) -> str:
    return "".join(c if c.isalnum() or c in "._+-" else "_" for c in stem)[:64] or "run"


def _supply_checks(stand: dict, safety: SafetyLimits, problems) -> None:
    """The paper's supply rule, and where an abort above the failure temperature fits.

    The controller's torque limits keep the driven test actuator and the load actuator together
    within the supply's current, so the supervisor's trip is the backstop, not the limit; and an
    abort above the failure temperature only where the failure itself is the run's end.
    """
    from hil.scenario.validation import MOTOR_FAILURE_C

    galil = stand["galil"]
    limit = galil.get("torque_limit") or {}
    if {"test", "load"} <= limit.keys() and limit["test"] + limit["load"] > safety.current_limit:
        problems.add("stand.galil.torque_limit", f"test {limit['test']:g} A + load "
                     f"{limit['load']:g} A may draw more than the {safety.current_limit:g} A "
                     "supply limit (safety.current_limit): the controller would let the "
                     "motors trip the run")
    if safety.temperature_abort > MOTOR_FAILURE_C and not safety.failure_is_end:
        problems.add("safety.temperature_abort", f"{safety.temperature_abort:g} °C is past "
                     f"the motor's failure at about {MOTOR_FAILURE_C:g} °C: only a run to "
                     "failure (safety.failure_is_end) sets its abort above it")


def _cross_checks(data: dict, stand: dict, profile: Profile, safety: SafetyLimits,
                  problems) -> None:
    """The rules that tie one value to another: the stand's figures bound the scenario's."""
    _profile_checks(data, stand, profile, safety, problems)
    _duty_checks(stand, profile, safety, problems)
    _supply_checks(stand, safety, problems)
    _wiring_checks(stand, problems)
    emulated = _link_checks(stand, problems)
    _fault_checks(data.get("fault", []), emulated, problems)


def _profile_checks(data: dict, stand: dict, profile: Profile, safety: SafetyLimits,
                    problems) -> None:
    """The profile within the stroke, the travel limit and the load path's reach.

    And timed events within the run.
    """
    from hil.scenario.validation import LOAD_CELL_RANGE_V, OF_LIMIT_V

    scales = stand["scales"]
    half_stroke = scales["stroke"] / 2
    if safety.travel_limit > half_stroke:
        problems.add("safety.travel_limit", f"{safety.travel_limit:g} m is past the "
                     f"±{half_stroke:g} m stroke")
    if profile.amplitude >= safety.travel_limit:
        problems.add("profile.amplitude", f"{profile.amplitude:g} m reaches the "
                     f"±{safety.travel_limit:g} m travel limit (safety.travel_limit): "
                     "the run would trip on its own profile")
    max_load = min(LOAD_CELL_RANGE_V / scales["load_cell_volts_per_newton"],
                   OF_LIMIT_V / scales["load_volts_per_newton"])
    if abs(profile.load) > max_load:
        problems.add("profile.load", f"{profile.load:g} N is beyond the ±{max_load:.0f} N the "
                     "load cell reads and the load axis can command")
    if profile.shape == "sweep" and profile.frequency_end <= profile.frequency:
        problems.add("profile.frequency_end", "a sweep must end above its start frequency")
    for n, entry in enumerate(data.get("fault", []), 1):
        if float(entry.get("onset", 0.0)) >= profile.duration:
            problems.add(f"fault[{n}].onset", f"{entry['onset']:g} s is after the run's "
                         f"{profile.duration:g} s: the fault would never act")
    for n, entry in enumerate(data.get("coupling", []), 1):
        if entry["at"] >= profile.duration:
            problems.add(f"coupling[{n}].at", f"{entry['at']:g} s is after the run's "
                         f"{profile.duration:g} s")


def _duty_checks(stand: dict, profile: Profile, safety: SafetyLimits, problems) -> None:
    """A run to failure runs inside the actuator's 100 % duty region (the paper's Fig. 10).

    The paper picked its run-to-failure profiles there so that only the injected fault ends
    the run: outside it a healthy motor would overheat too, and the failure time would be the
    profile's, not the fault's. A diagnostic run is too short to heat the winding to its limit
    and is not held to the duty region.
    """
    from hil.stand.envelope import operating_point

    if not safety.failure_is_end or not stand.get("actuator"):
        return
    op = operating_point(profile, ActuatorRating(**stand["actuator"]))
    for text in op.problems():
        problems.add("profile", f"a run to failure outside the actuator's 100 % duty region "
                     f"(stand.actuator, the paper's Fig. 10): {text}")


def _wiring_checks(stand: dict, problems) -> None:
    """One axis per actuator, one output per coupling, one input per signal."""
    axes = stand["axes"]
    if len(set(axes.values())) != len(axes):
        problems.add("stand.axes", f"each actuator needs its own axis, not {axes}")
    outputs = stand["coupling_outputs"]
    if len(set(outputs.values())) != len(outputs):
        problems.add("stand.coupling_outputs", "each coupling needs its own output")
    low = stand["daq"]["low"]
    inputs = [low["load_cell"], *low["thermocouples"].values()]
    if len(set(inputs)) != len(inputs):
        problems.add("stand.daq.low", f"two signals share one input: {inputs}")
    high = list(stand["daq"]["high"]["accelerometers"].values())
    if len(set(high)) != len(high):
        problems.add("stand.daq.high.accelerometers", f"two signals share one input: {high}")


def _link_checks(stand: dict, problems) -> bool:
    """Both links emulated or both real, and a real one that parses; True when emulated."""
    links = stand["links"]
    emulated = [links["galil"] == "emulated", links["daq"] == "emulated"]
    if any(emulated) and not all(emulated):
        problems.add("stand.links", "emulate both the Galil and the DAQ or neither: the "
                     "emulated plant is what both of them measure")
    if links["galil"] != "emulated":
        from drivers.galil.link import resolve

        try:
            resolve(links["galil"])
        except ValueError as exc:
            problems.add("stand.links.galil", str(exc))
    if links["daq"] != "emulated":
        try:
            parse_daq_link(links["daq"])
        except ConfigError as exc:
            problems.add("stand.links.daq", str(exc))
    environment = links.get("environment", "clean")
    if environment != "clean" and not all(emulated):
        problems.add("stand.links.environment", f"{environment!r}: a real stand brings its "
                     "own surroundings; the environment is the emulated stand's")
    elif environment != "clean":
        from emulators.plant.parameters import load_environment

        try:
            load_environment(environment)
        except (ValueError, OSError, KeyError) as exc:
            problems.add("stand.links.environment", f"{environment!r}: {exc} (shipped: "
                         "clean, realistic; or a TOML file with an [environment] table)")
    return all(emulated)


def _fault_checks(faults: list, emulated: bool, problems) -> None:
    """A component fault names an actuator and needs the emulated physics.

    A sensor fault names its sensor.
    """
    from emulators.plant import faults as plant_faults

    for n, entry in enumerate(faults, 1):
        where = f"fault[{n}]"
        if entry.get("kind") in plant_faults.COMPONENT_KINDS:
            if not emulated:
                # on real links the physics is real: sensor faults go into the host's data
                # path (hil.stand.injection), component faults cannot be made
                problems.add(where, f"a {entry['kind']}: a component fault cannot be "
                             "injected on real links (the physics is real); only sensor "
                             "faults are, in the host's data path")
            if "sensor" in entry:
                problems.add(f"{where}.sensor", f"a {entry['kind']} fault names an "
                             "actuator, not a sensor")
            continue
        if "sensor" not in entry:
            problems.add(f"{where}.sensor", f"a {entry['kind']} fault needs the sensor "
                         "it acts on")
        for key in ("actuator", "growth"):
            if key in entry:
                problems.add(f"{where}.{key}", f"a sensor fault ({entry['kind']}) takes "
                             "no " + key)


def _shipped(folder: str) -> list[str]:
    ref = resources.files("hil").joinpath(f"data/{folder}")
    return sorted(p.name[:-5] for p in ref.iterdir() if p.name.endswith(".toml"))


def _read_toml(name_or_path: str | Path, folder: str, what: str) -> tuple[dict, str]:
    """A ``.toml`` file by path, or a shipped one by name from ``hil/data/<folder>``.

    Returns its table and the source name every error gives.
    """
    path = Path(name_or_path)
    if path.suffix == ".toml" and path.exists():
        text, source = path.read_text(), str(path)
    else:
        ref = resources.files("hil").joinpath(f"data/{folder}/{name_or_path}.toml")
        if not ref.is_file():
            raise ConfigError(f"no {what} {name_or_path!r}: give a .toml file or one of "
                              f"{_shipped(folder)}")
        text, source = ref.read_text(), f"{name_or_path} (shipped)"
    try:
        return tomllib.loads(text), source
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{source}: not valid TOML: {exc}") from None


def set_environment(scenario: Scenario, environment: str) -> None:
    """Put an already validated scenario's emulated stand in ``environment``.

    Checked as the stand file's ``links.environment`` is.
    """
    from hil.scenario import validation as v

    stand = scenario.stand.with_environment(environment)
    problems = v.Problems(scenario.source)
    _link_checks(stand.as_dict(), problems)
    if problems:
        raise ConfigError("\n".join(problems.items))
    scenario.stand = stand


def load_scenario(name_or_path: str | Path, environment: str | None = None) -> Scenario:
    """A scenario file by path, or a shipped one by name (``demo``, ``sine_60s``, …).

    ``environment`` sets its stand's ``links.environment`` before it is validated.
    """
    data, source = _read_toml(name_or_path, "scenarios", "scenario")
    if environment is not None:
        data = copy.deepcopy(data)
        data.setdefault("stand", {}).setdefault("links", {})["environment"] = environment
    return scenario_from_dict(data, source)


@dataclass
class Injections:
    """What a flight replay takes from an injection file: faults, load switches, limits."""

    faults: list[dict]
    coupling: list[tuple[float, str]]
    safety: SafetyLimits
    seed: int
    source: str
    #: the stand's ``[recording]`` with the file's ``[stand.recording]`` over it (its policy)
    recording: RecordingSettings | None = None


def load_injections(name_or_path: str | Path, duration: float) -> Injections:
    """An injection file by path, or a shipped one by name (``flight_jam``).

    A scenario's ``[[fault]]``, ``[[coupling]]``, ``[safety]`` and ``seed`` without its
    ``[profile]`` (the flight is the profile). It is checked by the scenario's own schema and
    cross-checks, with the flight's ``duration`` standing in for the profile's.
    """
    data, source = _read_toml(name_or_path, "injections", "injection file")
    unknown = sorted(set(data) - {"fault", "coupling", "safety", "seed", "name", "stand"})
    unknown += sorted(f"stand.{k}" for k in set(data.get("stand", {})) - {"recording"})
    if unknown:
        raise ConfigError(f"{source}: {', '.join(unknown)}: an injection file holds fault, "
                          "coupling, safety, seed and stand.recording (the flight is the "
                          "profile)")
    # the lab profile only carries the flight's duration into the checks
    sc = scenario_from_dict({**data, "profile": {"shape": "sine", "amplitude": 0.0,
                                                 "duration": duration}}, source)
    return Injections(sc.faults, sc.coupling, sc.safety, sc.seed, source,
                      sc.stand.recording if "stand" in data else None)


def shipped_scenarios() -> list[str]:
    """The names of the shipped scenarios."""
    return _shipped("scenarios")
