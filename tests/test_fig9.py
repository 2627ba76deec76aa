"""The paper's Fig. 9 from a recording: the nominal model's estimates against what was
measured, close on a healthy run and apart where a jam drags the motor."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import hil
from hil.records.estimates import estimates_of

DEMO = Path(hil.__file__).parent / "data" / "scenarios" / "demo.toml"


def _record(folder: Path, name: str, jam: bool) -> Path:
    """The demo's profile for 40 s in lockstep, with its jam or without any fault."""
    text = DEMO.read_text().replace("duration = 1200.0", "duration = 40.0").replace(
        'name = "demo"', f'name = "{name}"')
    fault = '[[fault]]\nkind = "jam"\nactuator = "faulty"\nonset = 0.0\nmagnitude = 1.0\n'
    assert fault in text
    if not jam:
        text = text.replace(fault, "")
    scenario = folder / f"{name}.toml"
    scenario.write_text(text)
    run = subprocess.run([sys.executable, "-m", "hil.cli", "run", str(scenario), "--out",
                          str(folder)], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout + run.stderr
    return folder / f"hil-{name}.tdms"


def _rms(est: dict, name: str, after: float) -> float:
    import numpy as np

    keep = (est["t"] > after) & np.isfinite(est[name]) & np.isfinite(est[f"{name}_hat"])
    return float(np.sqrt(np.mean((est[name][keep] - est[f"{name}_hat"][keep]) ** 2)))


def test_fig9_from_the_cli_and_the_estimates_it_draws(tmp_path) -> None:
    jammed = _record(tmp_path, "jammed", jam=True)
    png = tmp_path / "fig9.png"
    run = subprocess.run([sys.executable, "-m", "hil.cli", "diagnose", str(jammed), "--fig9",
                          str(png)], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout + run.stderr
    assert png.stat().st_size > 10_000 and "Fig. 9 (estimated vs observed)" in run.stdout
    # Model 1's current estimate follows a healthy motor and leaves a jammed one
    healthy_path = _record(tmp_path, "healthy", jam=False)
    healthy = estimates_of(healthy_path)
    est = estimates_of(jammed)
    assert _rms(healthy, "current", 2.0) < 0.5 * _rms(est, "current", 2.0)
    assert _rms(healthy, "temperature", 2.0) < 0.5  # K: the thermal model on a healthy run
    # Model 2 estimates the position from the current: close on the healthy run, far on the
    # jammed one, whose extra current the nominal mechanics turn into motion
    m2 = estimates_of(healthy_path, which=2)
    assert "position_hat" in m2
    assert _rms(m2, "position", 2.0) < 0.2 * _rms(estimates_of(jammed, which=2), "position", 2.0)
    many = subprocess.run([sys.executable, "-m", "hil.cli", "diagnose", str(jammed),
                           str(jammed), "--fig9", str(png)], capture_output=True, text=True,
                          timeout=300)
    assert many.returncode == 2 and "--fig9 draws one recording" in many.stderr
