"""The stand against the paper's Section VIII figures (lockstep, full servo loop).

Run to failure with a jam on the faulty actuator: +40 lb push fails at 24.6 min, +50 lb at
9.73 min, −50 lb pull at 17.8 min (each ±15 %), the housing near 85 °C at the end; a nominal
actuator settles near 40 °C; the diagnostic experiments' profiles and loads never reach the
insulation's ageing temperature. The seed here is not one the calibration was tuned on.
"""

from __future__ import annotations

import math
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest
from rig import Rig

from hil.calibration import LB, PAPER_FAILURE_MIN, run_to_failure

SEED = 7


def _failure(load_lb: float) -> tuple[float, float | None, float]:
    r = run_to_failure(load_lb, seed=SEED, max_minutes=PAPER_FAILURE_MIN[load_lb] * 1.5)
    return load_lb, r.failed_at, r.housing_at_end


def _nominal() -> float:
    never = {"kind": "jam", "actuator": "faulty", "onset": 1e9}
    return run_to_failure(50.0, seed=SEED, actuator="nominal", jam=never,
                          max_minutes=25).housing_at_end


def test_run_to_failure_matches_the_paper() -> None:
    with ProcessPoolExecutor(2) as pool:
        failures = list(pool.map(_failure, PAPER_FAILURE_MIN))
        nominal = pool.submit(_nominal).result()
    for load_lb, failed_at, housing in failures:
        paper = PAPER_FAILURE_MIN[load_lb] * 60
        assert failed_at is not None, f"{load_lb:+} lb never failed"
        assert abs(failed_at / paper - 1) <= 0.15, (load_lb, failed_at / 60)
        assert 75 <= housing <= 100, (load_lb, housing)  # "about 85 °C"
    assert 35 <= nominal <= 45


def profile(kind: str, t: float) -> float:
    """Position as a fraction of the 40 mm amplitude for the diagnostic experiments."""
    phase = (0.25 * t) % 1.0
    if kind == "sine":
        return math.sin(2 * math.pi * phase)
    if kind == "triangle":
        return 4 * phase - 1 if phase < 0.5 else 3 - 4 * phase
    if kind == "trapezoid":
        return max(-1.0, min(1.0, 2.5 * (4 * phase - 1 if phase < 0.5 else 3 - 4 * phase)))
    f = 0.1 + 0.4 * (t % 20) / 20  # sweep 0.1 → 0.5 Hz over 20 s
    return math.sin(2 * math.pi * f * (t % 20))


@pytest.mark.parametrize("kind", ["sine", "triangle", "trapezoid", "sweep"])
@pytest.mark.parametrize("load_lb", [70.0, -70.0])
def test_diagnostic_runs_stay_healthy_indefinitely(kind: str, load_lb: float) -> None:
    """Steady-state winding temperature under continuous motion stays below ageing."""
    rig = Rig(seed=SEED)
    try:
        rig.servo()
        rig.command("SB 2")
        load = rig.stand.load
        volts_per_newton = load.metres_per_rad / (load.p.efficiency * load.p.torque_constant)
        counts = 0.04 * rig.stand.params.faulty.counts_per_rev / rig.stand.params.faulty.lead
        squares = []
        for k in range(1, 2001):
            t = k / 100
            rig.command(f"PAB={round(counts * profile(kind, t))};"
                        f"OFC={load_lb * LB * volts_per_newton:.4f}")
            rig.clock.sleep_until(t)
            if t > 2:
                squares.append(rig.stand.faulty.current ** 2)
        p = rig.stand.params.faulty
        i2 = float(np.mean(squares))
        winding = rig.stand.params.ambient_temperature
        for _ in range(50):  # the copper loss grows with the winding's own temperature
            power = i2 * p.resistance * (1 + p.resistance_tempco * (winding - 25))
            winding = rig.stand.params.ambient_temperature + power * (
                p.housing_to_ambient + p.winding_to_housing)
        assert winding < p.insulation_temperature - 5, winding
    finally:
        rig.close()
