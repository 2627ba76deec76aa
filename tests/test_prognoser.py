"""The GP-ensemble prognoser on a synthetic heating trajectory with a known end of life."""

from __future__ import annotations

import numpy as np

from reasoning.prognosis.prognoser import GPPrognoser, PrognosisConfig

TRUE_EOL = 2000.0  # s: the synthetic housing reaches 85 °C here


def housing(t: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """40 °C at t = 500 s, rising ever faster to 85 °C at 2000 s, with sensor noise."""
    u = np.clip((t - 500.0) / (TRUE_EOL - 500.0), 0.0, None)
    return 25.0 + 15.0 * np.minimum(t / 500.0, 1.0) + 45.0 * u ** 1.4 + rng.normal(0, 0.3,
                                                                                   t.size)


def run(seed: int, t_p: float, config: PrognosisConfig | None = None):
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, t_p, 1.0)
    prognoser = GPPrognoser(config or PrognosisConfig(q=20, k=60, seed=seed))
    prognoser.confirm_fault("jam")
    prognoser.add(t, housing(t, rng))
    return prognoser.predict(t_p)


def test_not_triggered_without_a_confirmed_fault() -> None:
    p = GPPrognoser(PrognosisConfig(q=5, k=20))
    p.add(np.arange(0, 1000.0), np.full(1000, 50.0))
    assert p.predict(1000.0) is None
    p.confirm_fault("spall")  # not a progressing fault of this feature
    assert p.predict(1000.0) is None


def test_recovers_a_known_end_of_life() -> None:
    prediction = run(seed=3, t_p=1600.0)
    assert prediction is not None
    assert prediction.crossing_fraction > 0.8
    assert abs(prediction.eol_mean - TRUE_EOL) / (TRUE_EOL - 1600.0) < 0.3  # RA on RUL ≥ 0.7
    low, high = prediction.eol_bounds
    # the 5-95 % EOL band reaches the truth to within a tenth of the true RUL
    slack = 0.1 * (TRUE_EOL - 1600.0)
    assert low - slack < TRUE_EOL < high + slack


def test_reproducible_for_a_seed() -> None:
    a, b = run(seed=5, t_p=1400.0), run(seed=5, t_p=1400.0)
    assert np.array_equal(a.eol_samples, b.eol_samples)
    assert not np.array_equal(a.eol_samples, run(seed=6, t_p=1400.0).eol_samples)
