"""``hil diagnose`` and ``hil prognose`` on a recording: the online code, fed from disk.

A recording replays as the blocks the live run produced (``recording.read_blocks``), so the
diagnoser and the prognoser see exactly what they saw live, in the same order of time.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import NamedTuple

from drivers.streams import SampleBlock, Stream
from hil.online.diagnoser import nominal_model, saturation_current, stand_wiring
from hil.online.prognoser import OnlinePrognosis, Schedule
from hil.records.recording import RecordingError, read_blocks, read_events, read_properties
from hil.scenario.config import embedded_stand
from hil.scenario.stand import StandConfig
from hil.stand.profiles import duty_period
from reasoning.diagnosis.diagnoser import diagnose
from reasoning.diagnosis.fit import NominalModelEstimator, frames_of
from reasoning.prognosis import PrognosisConfig

#: The streams each offline command reads; a recording without them is refused by name.
NEEDS = {"diagnose": (Stream.DATA_RECORD, Stream.DAQ_LOW), "prognose": (Stream.DAQ_LOW,)}


def _json(value, default):
    if isinstance(value, str):
        try:
            return json.loads(value)
        except ValueError:
            return default
    return value if value is not None else default


class Recording(NamedTuple):
    """A recording read back: its blocks, stand, watched actuator and properties."""
    blocks: list[SampleBlock]  # every stream's blocks, in time order
    stand: StandConfig  # the stand configuration the run used
    actuator: str  # the watched test actuator
    properties: dict  # the file's properties as recorded


def recorded_stand(props: dict, path: Path | str) -> StandConfig:
    """The stand a recording was made on, from its ``stand`` property.

    A recording made before a key existed has the shipped stand's value for it; one whose
    stand cannot be read is a RecordingError that says so.
    """
    recorded = _json(props.get("stand"), None)
    try:
        return StandConfig.from_dict(recorded if isinstance(recorded, dict) else {},
                                     base=embedded_stand())
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise RecordingError(f"{path}: its stand configuration cannot be read "
                             f"({type(exc).__name__}: {exc})") from None


def recording_context(path: Path, needs: tuple[str, ...] = ()) -> Recording:
    """A recording read once: blocks, stand, watched actuator and file properties.

    ``needs`` names the streams the caller reads: a file without them (empty, header-only,
    another program's TDMS) is refused with the names, rather than "diagnosed" as nominal.
    """
    props = read_properties(path)
    stand = recorded_stand(props, path)
    actuator = str(props.get("actuator", ""))
    if actuator not in ("nominal", "faulty"):
        config = _json(props.get("config"), {})
        axis = config.get("test_axis", stand.axes.faulty)
        actuator = "nominal" if axis == stand.axes.nominal else "faulty"
    streams = read_blocks(path)
    missing = [n for n in needs if not streams.get(n)]
    if missing:
        have = ", ".join(sorted(n for n, b in streams.items() if b)) or "none"
        raise RecordingError(f"{path}: no {' or '.join(missing)} stream (streams here: {have});"
                             " it is not a recording of a hil run, or one cut off before "
                             "its first second")
    blocks = sorted((b for bs in streams.values() for b in bs),
                    key=lambda b: b.t_last)
    return Recording(blocks, stand, actuator, props)


def diagnose_recording(path: Path, model: int = 1, nominal: str | None = None,
                       tree: str = "lazy", search: str = "best_first") -> dict:
    """Diagnose a recording offline, as the run would have; the result as a dict."""
    blocks, stand, actuator, _ = recording_context(path, NEEDS["diagnose"])
    # the recorded stand's environment picks its nominal model, as online
    environment = stand.links.environment
    result, events = diagnose(blocks, nominal_model(nominal, environment), model,
                              stand_wiring(stand, actuator),
                              saturation_current=saturation_current(stand), tree=tree,
                              search=search)
    return {"recording": str(path), "model": model, "actuator": actuator, "tree": tree,
            "diagnosis": result.as_dict(),
            "events": [{"t": e.t, "kind": e.kind, "text": e.text,
                        "candidates": list(e.candidates)} for e in events]}


def fit_recordings(paths: list[Path], out: Path) -> Path:
    """Fit a nominal model from recordings of nominal runs; returns the model's path."""
    runs = []
    for p in paths:
        blocks, stand, actuator, _ = recording_context(p, NEEDS["diagnose"])
        runs.append(frames_of(blocks, stand_wiring(stand, actuator)))
    NominalModelEstimator().fit(runs, source=[str(p) for p in paths]).save(out)
    return out


def prognose_recording(path: Path, fault: str = "jam", onset: float = 40.0,
                       threshold: float | None = None, interval: float = 30.0):
    """Predictions every ``interval`` s of the recording, armed by ``fault``.

    Armed from the start by ``fault`` (the diagnosis of the run, or the user's word for it); the
    recorded profile's duty cycle, if it has one, is the covariance's period.

    A run to failure (``failure_is_end``) is predicted as it was online: the crossing of
    the failure temperature with its article spread, scored against the failure the run
    ended at; another run against the crossing of its own stop temperature. The fifth
    value is that failure's stand time (None without one).
    """
    blocks, _, actuator, props = recording_context(path, NEEDS["prognose"])
    safety = _json(props.get("safety"), {})
    to_failure = bool(safety.get("failure_is_end"))
    default = PrognosisConfig()
    if threshold is None:
        threshold = default.threshold if to_failure else safety.get("temperature_abort", 85.0)
        spread = default.threshold_spread if to_failure else 0.0
    else:
        spread = 0.0  # the user's threshold is a set figure
    threshold = float(threshold)
    profile = _json(props.get("profile"), {})
    period = duty_period(float(profile.get("motion", 0.0)), float(profile.get("cooldown", 0.0)))
    config = PrognosisConfig(onset=onset, threshold=threshold, threshold_spread=spread,
                             fault_kinds=(fault,), period=period)
    online = OnlinePrognosis(f"tc_housing_{actuator}", config, Schedule(interval, True))
    online.confirm(fault, 0.0)
    low = [b for b in blocks if b.stream == Stream.DAQ_LOW]
    for b in low:
        online(b)
    failure = next((t for t, kind, _ in read_events(path) if kind == "safety.failure"), None)
    return online.finish(), low, f"tc_housing_{actuator}", threshold, failure
