"""``hil campaign`` end to end in a subprocess: a flight campaign, and the nominal fit."""

from __future__ import annotations

import json
import subprocess
import sys


def _hil(*args: str, timeout: float = 600) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "hil.cli", *args], capture_output=True,
                          text=True, timeout=timeout)


def test_a_flight_campaign_runs_and_scores(tmp_path) -> None:
    run = _hil("campaign", "diagnosis", "--flights", "synthetic", "--count", "nominal=1",
               "--count", "jam=1", "--workers", "2", "--out", str(tmp_path), "--json",
               str(tmp_path / "c.json"))
    assert run.returncode == 0, run.stdout + run.stderr
    answer = json.loads((tmp_path / "c.json").read_text())
    assert answer["scenarios"] == 2 and not answer["errors"]
    assert {r["spec"]["shape"] for r in answer["results"]} == {"flight"}
    assert answer["rows"]["nominal"]["correct"] == 1  # no false alarm in flight
    assert answer["rows"]["jam"]["correct"] == 1
    assert (tmp_path / "campaign-model1-seed1-flights.csv").exists()


def test_a_flight_campaign_over_a_folder_without_logs_is_refused(tmp_path) -> None:
    run = _hil("campaign", "diagnosis", "--flights", str(tmp_path))
    assert run.returncode == 2 and "no flight logs" in run.stderr


def test_the_nominal_fit_writes_a_model_the_diagnoser_loads(tmp_path) -> None:
    from reasoning.diagnosis.models import NominalModel

    run = _hil("campaign", "fit", "--scale", "0.05", "--workers", "2", "--out", str(tmp_path))
    assert run.returncode == 0, run.stdout + run.stderr
    model = NominalModel.load(tmp_path / "flea_nominal_model.json")
    assert len(model.current) == 7 and len(model.source) == 3
    assert "m1.current_shape.centre_per_agility" in model.sigma
