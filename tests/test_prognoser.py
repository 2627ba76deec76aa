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


def duty_cycle_housing(t: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A jammed housing under the run-to-failure duty cycle: first-order heating (τ 1000 s)
    for 30 s of every 45, none in cooldown; thermocouple noise 0.1 °C."""
    dt = t[1] - t[0]
    y = np.empty(t.size)
    temp = 25.0
    for i, moving in enumerate((t % 45.0) < 30.0):
        y[i] = temp
        temp += dt * ((0.25 if moving else 0.0) - (temp - 25.0) / 1000.0)
    return y + rng.normal(0, 0.1, t.size)


def test_duty_cycle_puts_the_crossing_inside_the_alpha_band() -> None:
    """Near the end the staircase decides when 85 °C is crossed: with the profile's period
    in the covariance the RUL is within the α = 10 % band; the smooth trend alone is not
    held to it (it may be up to half a cooldown off)."""
    rng = np.random.default_rng(4)
    t = np.arange(0.0, 3000.0, 0.5)
    y = duty_cycle_housing(t, rng)
    true_eol = float(t[np.argmax(y >= 85.0)])
    onset = float(t[np.argmax(y >= 40.0)])
    t_p = onset + 0.8 * (true_eol - onset)
    # this housing fails at exactly 85 °C: no article spread in the threshold
    p = GPPrognoser(PrognosisConfig(q=20, k=100, seed=1, period=45.0, threshold_spread=0.0))
    p.confirm_fault("jam")
    p.add(t[t <= t_p], y[t <= t_p])
    prediction = p.predict(t_p)
    rul = prediction.finite - t_p
    true_rul = true_eol - t_p
    assert prediction.crossing_fraction > 0.95
    inside = np.mean(np.abs(rul - true_rul) <= 0.1 * true_rul)
    assert inside >= 0.5  # the α-λ criterion with β = 0.5


def test_the_failure_temperature_spread_widens_the_eol_band() -> None:
    """Articles fail at housing temperatures spread around 85 °C: drawn into every
    trajectory's threshold, that spread widens the EOL band by about its own width over
    the housing's slope there, and its middle stays where the 85 °C crossing is."""
    rng = np.random.default_rng(4)
    t = np.arange(0.0, 3000.0, 0.5)
    y = duty_cycle_housing(t, rng)
    onset = float(t[np.argmax(y >= 40.0)])
    true_eol = float(t[np.argmax(y >= 85.0)])
    t_p = onset + 0.6 * (true_eol - onset)
    widths, middles = [], []
    for spread in (0.0, 2.0):
        p = GPPrognoser(PrognosisConfig(q=20, k=100, seed=1, period=45.0,
                                        threshold_spread=spread))
        p.confirm_fault("jam")
        p.add(t[t <= t_p], y[t <= t_p])
        prediction = p.predict(t_p)
        lo, hi = prediction.eol_bounds
        widths.append(hi - lo)
        middles.append(float(np.median(prediction.finite)))
    slope = float(np.polyfit(t[(t > true_eol - 300) & (t < true_eol)],
                             y[(t > true_eol - 300) & (t < true_eol)], 1)[0])  # K/s
    assert widths[1] > widths[0] + 0.5 * (2 * 1.645 * 2.0) / slope
    assert abs(middles[1] - middles[0]) < 0.25 * widths[1]
