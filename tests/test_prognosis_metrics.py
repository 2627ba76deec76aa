"""Prognostic metrics on hand-made prediction sets with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from reasoning.prognosis import (
    PredictionSet,
    alpha_lambda,
    convergence,
    cumulative_relative_accuracy,
    prognostic_horizon,
    relative_accuracy,
)

TRUE_EOL = 1000.0


def exact(times) -> PredictionSet:
    return PredictionSet(np.array(times), [np.full(10, TRUE_EOL)] * len(times), TRUE_EOL)


def test_perfect_predictions() -> None:
    ps = exact([100, 300, 500, 700, 900])
    assert prognostic_horizon(ps) == 900.0  # from the first prediction
    assert all(alpha_lambda(ps, lam) for lam in (0.25, 0.5, 0.75))
    assert relative_accuracy(ps, lam=0.5) == 1.0
    assert cumulative_relative_accuracy(ps) == 1.0
    assert convergence(ps) == 0.0


def test_known_values() -> None:
    # EOL predicted 200 s late at t=0, then 100 s late, then exact
    ps = PredictionSet(np.array([0.0, 400.0, 800.0]),
                       [np.array([1200.0]), np.array([1100.0]), np.array([1000.0])], TRUE_EOL)
    # α = 0.1 of (t_EoL − t_P) = 100 s: the second prediction is the first inside
    assert prognostic_horizon(ps, alpha=0.1) == 600.0
    # RUL* at t=400 is 600; predicted 700 → RA = 1 − 100/600
    assert relative_accuracy(ps, i=1) == pytest.approx(1 - 100 / 600)
    assert relative_accuracy(ps, i=0) == pytest.approx(1 - 200 / 1000)
    assert cumulative_relative_accuracy(ps) == pytest.approx(
        np.mean([0.8, 1 - 100 / 600, 1.0]))
    # λ = 0.5 → t_λ = 500, the prediction at 400: 700 vs cone [540, 660] → outside
    assert not alpha_lambda(ps, 0.5, alpha=0.1)
    assert alpha_lambda(ps, 0.5, alpha=0.2)  # cone [480, 720]
    # convergence: M = [200, 100, 0] at t = [0, 400, 800]
    m, t = np.array([200.0, 100.0]), np.array([0.0, 400.0, 800.0])
    area = np.sum(np.diff(t) * m)
    x_c = np.sum((t[1:] ** 2 - t[:-1] ** 2) * m) / (2 * area)
    y_c = np.sum(np.diff(t) * m ** 2) / (2 * area)
    assert convergence(ps) == pytest.approx(np.hypot(x_c, y_c))


def test_distribution_mass_and_stay() -> None:
    rng = np.random.default_rng(0)
    wide = rng.normal(TRUE_EOL, 400, 1000)  # mostly outside the ±90 s band
    tight = rng.normal(TRUE_EOL, 20, 1000)
    ps = PredictionSet(np.array([100.0, 500.0, 800.0]), [tight, wide, tight], TRUE_EOL)
    assert prognostic_horizon(ps, alpha=0.1) == 900.0
    assert prognostic_horizon(ps, alpha=0.1, stay=True) == 200.0
    with pytest.raises(ValueError):
        PredictionSet(np.array([2.0, 1.0]), [tight, tight], TRUE_EOL)
