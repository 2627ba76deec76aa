"""The stand against the paper's Section VIII figures (lockstep, full servo loop), within the
paper's supply: the controller's torque limits share 6 A at 28 V between the driven test
actuator and the load, as the bridge sets them.

Run to failure with a jam on the faulty actuator: +40 lb push fails at 24.6 min, +50 lb at
9.73 min, −50 lb pull at 17.8 min, each ±15 % on each of three seeds the calibration was not
fitted on (it was fitted on seed 0; the prognosis campaign runs twenty per load); the motor
fails with its housing near 85 °C; the combined current never passes 6 A; a nominal actuator
settles near 40 °C; the diagnostic experiments' profiles and loads never reach the
insulation's ageing temperature.
"""

from __future__ import annotations

import math
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest
from rig import Rig

from hil.campaigns.calibration import LB, PAPER_FAILURE_MIN, run_to_failure

HELD_SEEDS = (7, 8, 9)
SEED = HELD_SEEDS[0]
SUPPLY_A = 6.0


def _failure(case: tuple[float, int]) -> tuple[float, int, object]:
    load_lb, seed = case
    return load_lb, seed, run_to_failure(load_lb, seed=seed,
                                         max_minutes=PAPER_FAILURE_MIN[load_lb] * 1.5)


def _nominal() -> object:
    never = {"kind": "jam", "actuator": "faulty", "onset": 1e9}
    return run_to_failure(50.0, seed=SEED, actuator="nominal", jam=never, max_minutes=40)


@pytest.mark.timeout(400)  # three articles per load run to failure in lockstep
def test_run_to_failure_matches_the_paper_within_its_supply() -> None:
    cases = [(load_lb, seed) for seed in HELD_SEEDS for load_lb in PAPER_FAILURE_MIN]
    with ProcessPoolExecutor(2) as pool:
        runs = list(pool.map(_failure, cases))
        nominal = pool.submit(_nominal).result()
    for load_lb, seed, r in runs:
        paper = PAPER_FAILURE_MIN[load_lb] * 60
        assert r.failed_at is not None, f"{load_lb:+} lb, seed {seed}: never failed"
        assert abs(r.failed_at / paper - 1) <= 0.15, (load_lb, seed, r.failed_at / 60)
        assert 80.0 <= r.housing_at_end <= 90.0, (load_lb, seed, r.housing_at_end)
        assert r.peak_current <= SUPPLY_A, (load_lb, seed, r.peak_current)
        assert r.peak_current_instant <= SUPPLY_A, (load_lb, seed, r.peak_current_instant)
        # the jammed actuator still follows its profile until it fails (no off-on-error)
        assert r.tracking_max < 0.008, (load_lb, seed, r.tracking_max)
    housings = [r.housing_at_end for _, _, r in runs]
    assert 83.0 <= float(np.mean(housings)) <= 87.0  # "approximately 85 °C"
    assert float(np.std(housings)) > 0.3  # and not one number: the articles differ
    assert 35 <= nominal.housing_at_end <= 45
    assert nominal.peak_current <= SUPPLY_A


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


def _steady_winding(kind: str, load_lb: float) -> tuple[float, object]:
    """The winding's steady temperature under continuous ``kind`` motion at ``load_lb``
    (the copper loss of a 20 s sample, grown with the winding's own temperature)."""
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
        return winding, p
    finally:
        rig.close()


@pytest.mark.parametrize("kind", ["sine", "triangle", "trapezoid", "sweep"])
@pytest.mark.parametrize("load_lb", [50.0, -50.0])
def test_diagnostic_runs_stay_healthy_indefinitely(kind: str, load_lb: float) -> None:
    """Up to the run-to-failure loads, continuous motion never reaches ageing."""
    winding, p = _steady_winding(kind, load_lb)
    assert winding < p.insulation_temperature - 5, winding


@pytest.mark.parametrize("kind", ["sine", "sweep"])
@pytest.mark.parametrize("load_lb", [70.0, -70.0])
def test_the_heaviest_diagnostic_runs_stay_far_from_ageing(kind: str, load_lb: float) -> None:
    """At ±70 lb continuous motion is outside the 100 % duty region — the copper losses that
    let a jam reach 85 °C within 6 A take a nominal winding there too — but the housing's
    time constant keeps it more than ten minutes from ageing, twenty times the longest
    diagnostic run (30 s) and longer than a training run (240 s)."""
    winding, p = _steady_winding(kind, load_lb)
    ambient, limit = 25.0, p.insulation_temperature - 5
    if winding < limit:
        return
    tau = p.housing_capacity * p.housing_to_ambient
    minutes = -tau * math.log(1 - (limit - ambient) / (winding - ambient)) / 60
    assert minutes > 10.0, (winding, minutes)
