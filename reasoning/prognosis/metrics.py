"""Prognostic performance metrics (Saxena, Celaya, Saha, Saha and Goebel, IJPHM 2010).

A prediction set is, for each prediction time ``t_i``, samples of the predicted end of life
(EOL); the predicted RUL is ``EOL − t_i`` and the true RUL ``r*(i) = t_EoL − t_i``. Every
metric here works on **RUL**, not on the time of the event.

* Prognostic horizon: ``PH = t_EoL − t_{i_αβ}`` where ``i_αβ`` is the first prediction whose
  RUL distribution has at least ``β`` of its mass inside ``r*(i) ± α·t_EoL``. This is the
  band of the 2010 paper (a constant width proportional to EoL, measured here from the
  first prediction time so the width is ``α·(t_EoL − t_P)``; say so when comparing).
  ``stay=True`` also requires every later prediction to remain inside.
* α-λ accuracy: at ``t_λ = t_P + λ(t_EoL − t_P)``, is at least ``β`` of the RUL mass inside the
  cone ``[(1−α)·r*, (1+α)·r*]``? Evaluated at the prediction at or just before ``t_λ``.
* Relative accuracy: ``RA = 1 − |r* − ⟨r⟩| / r*`` with ⟨r⟩ the mean (or median) RUL.
* Cumulative relative accuracy: the mean RA over the predictions made up to ``t_λ`` (weights
  1, as ProgPy).
* Convergence of a non-negative error metric ``M(i)`` (here the RUL's absolute error): the
  distance from ``(t_P, 0)`` to the centroid of the area under ``M(t)``; smaller is better.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class PredictionSet:
    """Prediction times and, for each, EOL samples (any number per time)."""

    times: np.ndarray  # (n,)
    eol_samples: list[np.ndarray]  # n arrays of EOL samples, seconds
    true_eol: float

    def __post_init__(self) -> None:
        self.times = np.asarray(self.times, dtype=float)
        if len(self.eol_samples) != self.times.size:
            raise ValueError("one set of EOL samples per prediction time")
        if np.any(np.diff(self.times) <= 0):
            raise ValueError("prediction times must increase")

    @property
    def t_p(self) -> float:
        """The first prediction's time."""
        return float(self.times[0])

    def rul(self, i: int) -> np.ndarray:
        """The RUL samples of prediction ``i``."""
        return np.asarray(self.eol_samples[i], dtype=float) - self.times[i]

    def true_rul(self, i: int) -> float:
        """The true RUL at prediction ``i``."""
        return self.true_eol - float(self.times[i])

    def index_at(self, lam: float) -> int:
        """The prediction at or just before t_λ."""
        t_lam = self.t_p + lam * (self.true_eol - self.t_p)
        return max(0, int(np.searchsorted(self.times, t_lam + 1e-9, side="right")) - 1)


def _mass_inside(samples: np.ndarray, lo: float, hi: float) -> float:
    samples = samples[np.isfinite(samples)]
    if samples.size == 0:
        return 0.0
    return float(np.mean((samples >= lo) & (samples <= hi)))


def prognostic_horizon(ps: PredictionSet, alpha: float = 0.1, beta: float = 0.5,
                       stay: bool = False) -> float:
    """PH in seconds (0 when no prediction ever enters the band)."""
    width = alpha * (ps.true_eol - ps.t_p)
    inside = [
        _mass_inside(ps.rul(i), ps.true_rul(i) - width, ps.true_rul(i) + width) >= beta
        for i in range(ps.times.size)
    ]
    for i, ok in enumerate(inside):
        if ok and (not stay or all(inside[i:])):
            return ps.true_eol - float(ps.times[i])
    return 0.0


def alpha_lambda(ps: PredictionSet, lam: float, alpha: float = 0.1, beta: float = 0.5) -> bool:
    """The α-λ test: is the RUL's mass within ±α of the truth at λ at least β?"""
    i = ps.index_at(lam)
    r = ps.true_rul(i)
    return _mass_inside(ps.rul(i), (1 - alpha) * r, (1 + alpha) * r) >= beta


def relative_accuracy(ps: PredictionSet, lam: float | None = None, i: int | None = None,
                      central: str = "mean") -> float:
    """Relative accuracy at λ (or of prediction ``i``)."""
    if i is None:
        i = ps.index_at(0.0 if lam is None else lam)
    samples = ps.rul(i)
    samples = samples[np.isfinite(samples)]
    if samples.size == 0:
        return float("-inf")
    estimate = float(np.median(samples) if central == "median" else np.mean(samples))
    r = ps.true_rul(i)
    return 1.0 - abs(r - estimate) / r


def cumulative_relative_accuracy(ps: PredictionSet, lam: float = 1.0) -> float:
    """Cumulative relative accuracy of the predictions up to λ."""
    last = ps.index_at(lam)
    return float(np.mean([relative_accuracy(ps, i=i) for i in range(last + 1)]))


def convergence(ps: PredictionSet) -> float:
    """Convergence of the mean RUL's absolute error (needs at least two predictions)."""
    t = ps.times
    m = np.array([abs(ps.true_rul(i) - float(np.nanmean(ps.rul(i)))) for i in range(t.size)])
    dt = np.diff(t)
    area = np.sum(dt * m[:-1])
    if area == 0:
        return 0.0
    x_c = np.sum((t[1:] ** 2 - t[:-1] ** 2) * m[:-1]) / (2 * area)
    y_c = np.sum(dt * m[:-1] ** 2) / (2 * area)
    return float(np.hypot(x_c - ps.t_p, y_c))
