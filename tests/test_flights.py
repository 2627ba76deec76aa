"""Flights as the FLEA flew them: faults and load switches injected into a replay, a
diagnoser that follows the load and stays quiet on healthy flights, and the paper's flight
experiment (a jam in flight, prognosis to the 60 °C stop) from one command."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest


def _replay(tmp_path, *args: str, timeout: float = 300) -> tuple[subprocess.CompletedProcess,
                                                                  dict | None]:
    run = subprocess.run([sys.executable, "-m", "hil.cli", "replay", *args, "--out",
                          str(tmp_path), "--json", str(tmp_path / "r.json")],
                         capture_output=True, text=True, timeout=timeout)
    path = tmp_path / "r.json"
    return run, json.loads(path.read_text()) if path.exists() else None


def test_healthy_synthetic_flights_raise_no_alarm() -> None:
    """Flights with manoeuvres, turbulence and pull-ups on seeds the nominal model was not
    fitted on: the diagnoser stays quiet (the figure over 60 flights is in
    docs/performance.md; three here)."""
    from hil.campaigns.diagnosis import FLIGHT_SECONDS, Spec, run_scenario

    for k, seed in enumerate((9001, 9002, 9003)):
        out = run_scenario(Spec(k, "nominal", "flight", 0.0, 0.0, 0.0, seed, None,
                                duration=FLIGHT_SECONDS))
        assert out["end"] == "complete", out["reason"]
        assert out["model1"]["detected_at"] is None, (seed, out["model1"])


def test_a_load_switch_in_flight_is_followed_by_the_diagnoser(tmp_path) -> None:
    """The load moves to the nominal actuator 20 s in; the diagnoser of the faulty one ends
    there and a new one watches the nominal one — neither sees a fault in a healthy stand
    (a diagnoser left on the first actuator called the switch a position sensor failure)."""
    run, answer = _replay(tmp_path, "synthetic:4:40", "--faults", "switch_load")
    assert run.returncode == 0, run.stdout + run.stderr
    d = answer["diagnosis"]
    assert d["actuator"] == "nominal" and d["detected_at"] is None, d["events"][:3]
    (before,) = d["segments"]
    assert before["actuator"] == "faulty" and before["detected_at"] is None
    # the switch is 20 s into the run; stand time began when the actuator had reached the
    # flight's first position, so the coupling event says where that is
    (switch,) = [e for e in answer["report"]["events"] if e["kind"] == "coupling"]
    assert before["until"] == pytest.approx(switch["t"], abs=0.1)
    kinds = [e["kind"] for e in answer["report"]["events"]]
    assert "coupling" in kinds and "diagnosis.follow" in kinds
    # tracking is judged on the axis that is driven: a few mm, not the 40 mm stroke
    assert answer["result"]["tracking_max_m"] < 0.01


@pytest.mark.timeout(400)  # fourteen minutes of flight in lockstep, then offline
def test_the_flight_experiment_heats_diagnoses_and_predicts_within_6_a(tmp_path) -> None:
    """The paper's flight experiment from one command (``--faults flight_jam``), its first 14
    minutes: the jam is isolated in flight, the housing passes the 40 °C onset and the
    prognoser predicts the 60 °C stop, all inside the paper's 6 A (the whole flight to the
    stop, 45 minutes of stand time, is in docs/performance.md)."""
    run, answer = _replay(tmp_path, "synthetic:0:840", "--faults", "flight_jam")
    assert run.returncode == 0, run.stdout + run.stderr
    assert answer["diagnosis"]["candidates"] == ["jam"], answer["diagnosis"]
    assert answer["result"]["peak_current"] <= 6.0
    prognosis = answer["prognosis"]
    assert prognosis["onset_time"] is not None and prognosis["onset_time"] < 800.0
    assert prognosis["predictions"], prognosis
    assert (tmp_path / "hil-replay-synthetic-0-flight_jam-fig16-flight-prognosis.png").exists()
    # the same prognosis offline, from the recording: the flight's 60 °C stop is its threshold,
    # and a flight that has not reached it has nothing to be scored against
    recording = tmp_path / "hil-replay-synthetic-0-flight_jam.tdms"
    offline = subprocess.run([sys.executable, "-m", "hil.cli", "prognose", str(recording),
                              "--out", str(tmp_path / "offline")],
                             capture_output=True, text=True, timeout=300)
    assert offline.returncode == 0, offline.stdout + offline.stderr
    assert "predictions; the housing never reached 60 °C" in " ".join(offline.stdout.split())


@pytest.mark.parametrize(("text", "says"), [
    ("[[fault]]\nkind = \"jam\"\nactuator = \"faulty\"\nonset = 900.0\n", "onset"),
    ("[profile]\nshape = \"sine\"\n", "the flight is the profile"),
    ("[[coupling]]\nat = 80.0\nactuator = \"nominal\"\n", "after the run's"),
    ("not toml [", "not valid TOML"),
])
def test_a_bad_injection_file_is_refused_before_anything_moves(tmp_path, text, says) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    run, answer = _replay(tmp_path, "synthetic:1:30", "--faults", str(path))
    assert run.returncode == 2 and answer is None
    assert says in run.stderr and str(path) in run.stderr and "Traceback" not in run.stderr
    assert not list(tmp_path.glob("*.tdms"))
