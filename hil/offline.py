"""``hil diagnose`` and ``hil prognose`` on a recording: the online code, fed from disk.

A recording replays as the blocks the live run produced (``recording.read_blocks``), so the
diagnoser and the prognoser see exactly what they saw live, in the same order of time.
"""

from __future__ import annotations

import json
from pathlib import Path

from drivers.streams import SampleBlock
from reasoning.diagnosis.diagnoser import Diagnoser
from reasoning.diagnosis.fit import fit, frames_of
from reasoning.prognosis import PrognosisConfig

from .config import embedded_stand
from .diagnosis import nominal_model, stand_wiring
from .prognosis import OnlinePrognosis
from .recording import read_blocks, read_properties


def _json(value, default):
    if isinstance(value, str):
        try:
            return json.loads(value)
        except ValueError:
            return default
    return value if value is not None else default


def recording_context(path: Path) -> tuple[list[SampleBlock], dict, str]:
    """Blocks in time order, the stand configuration and the watched actuator."""
    props = read_properties(path)
    stand = _json(props.get("stand"), None) or embedded_stand()
    actuator = str(props.get("actuator", ""))
    if actuator not in ("nominal", "faulty"):
        config = _json(props.get("config"), {})
        axis = config.get("test_axis", stand["axes"]["faulty"])
        actuator = "nominal" if axis == stand["axes"]["nominal"] else "faulty"
    streams = read_blocks(path)
    blocks = sorted((b for bs in streams.values() for b in bs),
                    key=lambda b: float(b.times()[-1]))
    return blocks, stand, actuator


def diagnose_recording(path: Path, model: int = 1, nominal: str | None = None) -> dict:
    blocks, stand, actuator = recording_context(path)
    d = Diagnoser(nominal_model(nominal), model, stand_wiring(stand, actuator))
    for b in blocks:
        d.add(b)
    d.finish()
    return {"recording": str(path), "model": model, "actuator": actuator,
            "diagnosis": d.result.as_dict(),
            "events": [{"t": e.t, "kind": e.kind, "text": e.text,
                        "candidates": list(e.candidates)} for e in d.events]}


def fit_recordings(paths: list[Path], out: Path) -> Path:
    runs = []
    for p in paths:
        blocks, stand, actuator = recording_context(p)
        runs.append(frames_of(blocks, stand_wiring(stand, actuator)))
    fit(runs, source=[str(p) for p in paths]).save(out)
    return out


def prognose_recording(path: Path, fault: str = "jam", onset: float = 40.0,
                       threshold: float | None = None, interval: float = 30.0):
    """Predictions every ``interval`` s of the recording, armed from the start by ``fault``
    (the diagnosis of the run, or the user's word for it)."""
    blocks, _, actuator = recording_context(path)
    props = read_properties(path)
    safety = _json(props.get("safety"), {})
    threshold = float(threshold if threshold is not None else safety.get("temperature_abort", 85.0))
    config = PrognosisConfig(onset=onset, threshold=threshold, fault_kinds=(fault,))
    from .prognosis import Schedule

    online = OnlinePrognosis(f"tc_housing_{actuator}", config, Schedule(interval, True))
    online.confirm(fault, 0.0)
    low = [b for b in blocks if b.stream == "daq_low"]
    for b in low:
        online(b)
    return online.finish(), low, f"tc_housing_{actuator}", threshold
