"""``hil campaign prognosis``: runs to failure predicted all the way, scored for how often the
prognoser's 90 % band held the actual failure (the full figure — 20 articles per load — is in
docs/performance.md; here two articles at +50 lb, end to end in a subprocess)."""

from __future__ import annotations

import json
import subprocess
import sys


def test_a_prognosis_campaign_scores_band_coverage(tmp_path) -> None:
    out = tmp_path / "p.json"
    run = subprocess.run([sys.executable, "-m", "hil.cli", "campaign", "prognosis", "--runs", "2",
                          "--seed", "300", "--load", "+50lb", "--workers", "2",
                          "--out", str(tmp_path), "--json", str(out)],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "the 90 % EOL band held the failure" in " ".join(run.stdout.split())
    s = json.loads(out.read_text())
    (row,) = s["by_load"].values()
    assert row["runs"] == row["failed"] == 2
    assert abs(row["failure_min_mean"] / 9.73 - 1) <= 0.15
    assert 80.0 <= row["housing_at_failure_mean"] <= 90.0
    # each run's predictions from λ = 0.5 are scored against its own failure time; with two
    # articles the share is coarse, but a band as narrow as a second would hold almost none
    assert row["predictions_from_half"] >= 8
    assert 0.5 <= s["coverage_from_half"] <= 1.0
    for r in s["results"]:
        assert r["band_width_from_half"] > 10.0  # s: the failure temperature's spread
    assert (tmp_path / "prognosis-campaign-seed300-fig11-temperature.png").exists()


def test_a_load_the_paper_did_not_run_is_refused() -> None:
    run = subprocess.run([sys.executable, "-m", "hil.cli", "campaign", "prognosis",
                          "--load", "+45lb"], capture_output=True, text=True, timeout=60)
    assert run.returncode == 2 and "--load takes the paper's loads" in run.stderr
