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
    assert run.returncode == 2 and "no readable flight logs" in run.stderr


def test_a_flight_campaign_over_logs_cuts_them_into_segments(tmp_path) -> None:
    """A folder of logs: each is cut into 60 s segments taken in turn; an unreadable one is
    left out with a warning, not the campaign's end."""
    from drivers.mavlink.synthetic import make_flight

    logs = tmp_path / "logs"
    logs.mkdir()
    make_flight(logs / "long.tlog", seconds=130.0, seed=77)
    (logs / "junk.tlog").write_bytes(b"not a log" * 40)
    run = _hil("campaign", "diagnosis", "--flights", str(logs), "--count", "nominal=2",
               "--workers", "2", "--out", str(tmp_path), "--json", str(tmp_path / "c.json"))
    assert run.returncode == 0, run.stdout + run.stderr
    assert "warning: left out:" in run.stderr and "junk.tlog" in run.stderr
    assert "2 flight segments of 60 s from 2 log(s)" in run.stdout
    answer = json.loads((tmp_path / "c.json").read_text())
    assert sorted(r["spec"]["start"] for r in answer["results"]) == [0.0, 60.0]
    assert answer["rows"]["nominal"]["correct"] == 2 and not answer["errors"]


def test_the_nominal_fit_writes_a_model_the_diagnoser_loads(tmp_path) -> None:
    from reasoning.diagnosis.models import NominalModel

    # every 25th of the training set: two 30 s lab runs and a 60 s flight, both groups fitted
    run = _hil("campaign", "fit", "--scale", "0.04", "--workers", "2", "--out", str(tmp_path))
    assert run.returncode == 0, run.stdout + run.stderr
    model = NominalModel.load(tmp_path / "flea_nominal_model.json")
    assert len(model.current) == 7 and len(model.source) == 3
    assert "m1.current_shape.centre_per_agility" in model.sigma


def test_campaign_workers_run_below_a_live_runs_priority() -> None:
    """A campaign beside a run on the real-time clock leaves it the CPU it needs."""
    import os

    from hil.campaigns.pool import BATCH_NICENESS, campaign_pool

    with campaign_pool(1) as pool:
        worker = pool.submit(os.nice, 0).result(timeout=60)
    assert worker == min(os.nice(0) + BATCH_NICENESS, 19)
