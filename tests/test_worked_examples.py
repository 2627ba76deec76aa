"""The paper's two worked examples of diagnosis, run as a user runs them.

The shipped scenarios ``example_jam`` (a jam from 17 s) and ``example_drift`` (a housing
thermocouple drifting from 12 s) go through ``hil run`` and ``hil diagnose`` in
subprocesses. What is checked is the paper's chain of reasoning in its own symbols: which
residual deviates and how (+, −, 0 and the slope), which ambiguity set that leaves, and the
feature that isolates the fault — for the jam the nut's vibration energy, low where a spall's
is high.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from reasoning.diagnosis.tree import FeatureTable, lazy_isolate


def hil(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "hil.cli", *args], capture_output=True,
                          text=True, timeout=300)


def run_example(name: str, folder: Path) -> dict:
    out = folder / f"{name}.json"
    run = hil("run", name, "--out", str(folder), "--json", str(out))
    assert run.returncode == 0, run.stdout + run.stderr
    return json.loads(out.read_text())["diagnosis"]


def candidates(event: dict) -> list[str]:
    return event["text"].removeprefix("candidates: ").split(", ")


def test_the_jam_at_17_s_is_isolated_by_low_vibration_energy(tmp_path) -> None:
    d = run_example("example_jam", tmp_path)
    events = d["events"]
    detection = next(e for e in events if e["kind"] == "detection")
    assert 17.0 < detection["t"] < 20.0
    assert detection["text"] == "fault detected: current_friction +"
    assert d["magnitudes"]["current_friction"] == "+"
    # the residuals leave the faults that drag alike; the features split them
    first = next(k for k, e in enumerate(events) if e["kind"] == "feature")
    before = [e for e in events[:first] if e["kind"] == "ambiguity"][-1]
    assert {"jam", "spall"} <= set(candidates(before))
    vibration = next(e for e in events if e["text"].startswith("vibration_energy = "))
    assert vibration["text"].endswith("(low)")
    assert float(vibration["text"].split()[2]) < 0.75
    after = [e for e in events if e["kind"] == "ambiguity" and e["t"] >= vibration["t"]]
    assert candidates(after[-1]) == ["jam"]
    assert d["candidates"] == ["jam"] and d["final"]


def test_low_vibration_energy_is_what_splits_a_jam_from_a_spall() -> None:
    """On the shipped fault-feature table: with the energy low only the jam stays."""
    table = FeatureTable.shipped()
    levels = {"vibration_energy": "low", "current_saturation": "normal"}
    group, _ = lazy_isolate(["jam", "spall", "motor_failure"], table, levels.get)
    assert group == ["jam"]
    levels["vibration_energy"] = "high"
    group, _ = lazy_isolate(["jam", "spall", "motor_failure"], table, levels.get)
    assert group == ["spall"]


def test_the_temperature_drift_grows_where_a_bias_stays(tmp_path) -> None:
    d = run_example("example_drift", tmp_path)
    detection = next(e for e in d["events"] if e["kind"] == "detection")
    assert 12.0 < detection["t"] < 18.0
    assert detection["text"] == "fault detected: temperature +"
    assert d["magnitudes"]["temperature"] == "+"
    # Model 1 (online): the current residual says the motor is healthy, so only the
    # thermocouple's gain and drift remain; a gain error also grows on a heating housing
    assert d["magnitudes"] == {"temperature": "+"}
    assert set(d["candidates"]) == {"temperature_sensor_drift", "temperature_sensor_scaling"}
    # Model 2 (offline, on the same recording): the residual keeps growing — a drift
    out = tmp_path / "model2.json"
    diag = hil("diagnose", str(tmp_path / "hil-example_drift.tdms"), "--model", "2",
               "--json", str(out))
    assert diag.returncode == 0, diag.stdout + diag.stderr
    result = json.loads(out.read_text())["diagnosis"]
    assert result["magnitudes"]["temperature"] == "+"
    assert result["slopes"]["temperature"] == "+"
    assert result["candidates"] == ["temperature_sensor_drift"]
