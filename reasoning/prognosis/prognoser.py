"""The GP-ensemble prognoser: end of life of a progressing fault from its health feature.

Triggered by a confirmed progressing fault (a jam by default) once the health feature —
the faulty actuator's housing temperature — has crossed its onset (40 °C). At each
prediction time it draws q subsets of up to k points uniformly from the history since onset,
fits one GP per subset by marginal likelihood (:class:`~reasoning.prognosis.gp.GPBatch`,
warm-started from the previous prediction), samples trajectories from every GP's posterior
and takes their first crossings of the failure threshold (85 °C) as samples of the end of
life; RUL = EOL − t. Trajectories that never cross within the horizon count as "beyond it".

The failure threshold is not one number: articles of one design fail at housing temperatures
spread around it (the paper's Fig. 11). Each sampled trajectory gets its own threshold drawn
from that spread (``threshold_spread``), so the EOL distribution carries the uncertainty of
the failure temperature as well as the trajectory's, and its bands can contain the actual
failure as often as they claim to.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .gp import GPBatch, initial, time_like


@dataclass(frozen=True)
class PrognosisConfig:
    """The prognoser's settings: onset, threshold and its spread, the GP ensemble."""
    onset: float = 40.0  # °C, health-feature value that starts prognosis
    threshold: float = 85.0  # °C, failure
    threshold_spread: float = 1.5  # °C, 1σ of the failure temperature from article to article
    fault_kinds: tuple[str, ...] = ("jam",)  # confirmed faults that trigger it
    q: int = 50  # GPs per prediction
    k: int = 100  # points per GP
    samples_per_gp: int = 10  # posterior trajectories per GP
    horizon: float = 3.0  # predict up to this many times the span since onset ...
    min_horizon: float = 1800.0  # ... and at least this far past onset, s (early on the
    # span is short and three of it ends before any trajectory can reach the threshold)
    period: float | None = None  # s, the profile's duty cycle (motion + cooldown), which
    # the covariance then repeats; None for a profile that never rests
    scan: int = 300  # points of the predictive mean scanned for where crossings can be
    grid: int = 80  # points per sampled trajectory, over the window crossings can fall in
    iterations: int = 6  # Newton steps per prediction (warm-started; two or three suffice)
    tol: float = 1e-3  # nats: a GP whose step gains less has converged
    seed: int = 0


@dataclass
class Prediction:
    """One prediction: its EOL samples, mean trajectory and band."""
    t_p: float
    eol_samples: np.ndarray  # seconds; inf = no crossing within the horizon
    grid: np.ndarray  # times of the mean trajectory and band, from t_p to the horizon
    mean: np.ndarray  # ensemble mean trajectory (the GPs' predictive means averaged)
    band: np.ndarray  # (2, n) mean ± 2σ of the ensemble (the GPs' predictive mixture)

    @property
    def finite(self) -> np.ndarray:
        """The EOL samples that crossed the threshold."""
        return self.eol_samples[np.isfinite(self.eol_samples)]

    @property
    def crossing_fraction(self) -> float:
        """The share of samples that crossed the threshold."""
        return float(np.isfinite(self.eol_samples).mean())

    @property
    def eol_mean(self) -> float:
        """Mean EOL of the crossing samples (inf if none crossed)."""
        f = self.finite
        return float(f.mean()) if f.size else float("inf")

    @property
    def eol_bounds(self) -> tuple[float, float]:
        """The 90 % EOL interval (5th and 95th percentiles)."""
        f = self.finite
        if not f.size:
            return float("inf"), float("inf")
        return float(np.percentile(f, 5)), float(np.percentile(f, 95))

    @property
    def rul_mean(self) -> float:
        """Mean RUL."""
        return self.eol_mean - self.t_p


class GPPrognoser:
    """The Gaussian-process prognoser: an ensemble of GPs on subsets of the health feature."""
    def __init__(self, config: PrognosisConfig | None = None) -> None:
        self.config = config or PrognosisConfig()
        self.rng = np.random.default_rng(self.config.seed)
        self._t: list[np.ndarray] = []
        self._y: list[np.ndarray] = []
        self.onset_time: float | None = None
        self.fault: str | None = None
        self._theta: np.ndarray | None = None  # last optimum (median over the GPs) ...
        self._theta_span = 1.0  # ... and the input scale it was found at, s

    def confirm_fault(self, kind: str) -> None:
        """Diagnosis confirmed a fault; only progressing kinds arm the prognoser."""
        if kind in self.config.fault_kinds:
            self.fault = kind

    def add(self, t: np.ndarray, y: np.ndarray) -> None:
        """Health-feature samples (times in s, values in the feature's unit)."""
        t, y = np.asarray(t, dtype=float), np.asarray(y, dtype=float)
        keep = np.isfinite(y)
        t, y = t[keep], y[keep]
        if self.onset_time is None:
            above = np.flatnonzero(y >= self.config.onset)
            if above.size:
                self.onset_time = float(t[above[0]])
        if self.onset_time is not None:
            after = t >= self.onset_time
            self._t.append(t[after])
            self._y.append(y[after])

    @property
    def triggered(self) -> bool:
        """Whether a confirmed fault and the onset have both been seen."""
        return self.fault is not None and self.onset_time is not None

    def history(self) -> tuple[np.ndarray, np.ndarray]:
        """The health feature since onset (times, values): a copy a worker can own."""
        if not self._t:
            return np.zeros(0), np.zeros(0)
        return np.concatenate(self._t), np.concatenate(self._y)

    def predict(self, t_p: float,
                history: tuple[np.ndarray, np.ndarray] | None = None) -> Prediction | None:
        """A prediction at ``t_p`` from the history up to it (None until triggered).

        ``history`` is a snapshot from :meth:`history`: a worker thread predicts from it
        while the caller goes on adding samples.
        """
        onset = self.onset_time
        if self.fault is None or onset is None:  # not triggered yet
            return None
        t, y = history if history is not None else self.history()
        if t.size == 0:
            return None
        keep = t <= t_p
        t, y = t[keep], y[keep]
        cfg = self.config
        if t.size < 10:
            return None
        span = max(t_p - onset, 1e-6)
        k = min(cfg.k, t.size)
        idx = np.sort(np.array([self.rng.choice(t.size, k, replace=False)
                                for _ in range(cfg.q)]), axis=1)
        x = (t[idx] - onset) / span
        period = cfg.period / span if cfg.period else None
        cycle = period is not None
        if self._theta is None or self._theta.size != initial(cycle).size:
            first = GPBatch(period=period, iterations=40).fit(x[:1], y[idx][:1])
            start = first.theta_[0]
        else:  # the times among the hyperparameters rescale with the span
            start = self._theta + time_like(cycle) * np.log(self._theta_span / span)
        batch = GPBatch(period=period, start=start, iterations=cfg.iterations,
                        tol=cfg.tol).fit(x, y[idx])
        self._theta = np.median(batch.theta_, axis=0)
        self._theta_span = span
        # the ensemble's mean and 2σ band from now to the horizon, and from their envelope
        # the window the crossings can fall in (3σ either side): trajectories are sampled
        # there only, finely enough to resolve the duty cycle's steps
        now = (t_p - onset) / span
        scan = np.linspace(now, max(cfg.horizon, cfg.min_horizon / span), cfg.scan)
        means, stds = batch.predict(scan)  # (q, scan)
        mean = means.mean(axis=0)
        spread = np.sqrt(np.maximum((stds ** 2 + means ** 2).mean(axis=0) - mean ** 2, 0.0))
        band = np.stack([mean - 2.0 * spread, mean + 2.0 * spread])
        times = onset + scan * span
        lowest = cfg.threshold - 3.0 * cfg.threshold_spread
        highest = cfg.threshold + 3.0 * cfg.threshold_spread
        above_early = np.flatnonzero((means + 3.0 * stds).max(axis=0) >= lowest)
        if not above_early.size:  # no GP gets near the threshold within the horizon
            return Prediction(t_p, np.full(cfg.q * cfg.samples_per_gp, np.inf), times, mean,
                              band)
        above_late = np.flatnonzero((means - 3.0 * stds).min(axis=0) >= highest)
        lo = scan[max(above_early[0] - 1, 0)]
        hi = scan[min(above_late[0] + 1, scan.size - 1)] if above_late.size else scan[-1]
        xs = np.linspace(lo, hi, cfg.grid)
        draws = batch.sample(xs, cfg.samples_per_gp, self.rng)  # (q, n, m)
        trajectories = draws.reshape(-1, xs.size)
        window = onset + xs * span
        limits = cfg.threshold + cfg.threshold_spread * self.rng.standard_normal(
            trajectories.shape[0]) if cfg.threshold_spread else np.full(
            trajectories.shape[0], cfg.threshold)
        crossed = trajectories >= limits[:, None]
        first = np.argmax(crossed, axis=1)
        any_crossing = crossed.any(axis=1)
        # beyond the window: beyond the horizon if the window reaches it, else (a
        # trajectory more than 3σ below every GP's mean) at the window's end
        beyond = np.inf if not above_late.size else window[-1]
        eol = np.where(any_crossing, window[first], beyond)
        # the crossing between grid points, by linear interpolation
        i = np.clip(first, 1, xs.size - 1)
        rows = np.arange(trajectories.shape[0])
        y0, y1 = trajectories[rows, i - 1], trajectories[rows, i]
        frac = np.clip((limits - y0) / np.where(y1 != y0, y1 - y0, 1.0), 0.0, 1.0)
        refined = window[i - 1] + frac * (window[i] - window[i - 1])
        eol = np.where(any_crossing & (first > 0), refined, eol)
        return Prediction(t_p, eol, times, mean, band)
