"""The nominal model from nominal runs: its parameters, then the noise of every test.

The parameters come first (current and thermal models by least squares, the healthy
vibration energy), then every nominal run goes through the residual generator once more and
the spread of each channel's window statistic, and of its trend over the slope window, is
what the Z-tests compare against. Nominal runs of every profile shape and load the
diagnoser will see belong in the set: the spread is where the model's own errors go.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import numpy as np
from scipy.optimize import minimize

from drivers.streams import SampleBlock

from .frames import FrameBuilder, Frames, Wiring
from .models import (
    NominalModel,
    fit_current,
    fit_load_force,
    fit_thermal,
    fit_vibration,
    force_rate,
    kinematics,
)
from .residuals import CHANNELS, ResidualGenerator
from .ztest import DetectionSettings

Run = tuple[Frames, tuple[np.ndarray, np.ndarray]]


def frames_of(blocks: Iterable[SampleBlock], wiring: Wiring | None = None) -> Run:
    """Frames and the accelerometer of one run, from its blocks (any order of streams)."""
    fb = FrameBuilder(wiring, accel_seconds=3600.0)
    parts = []
    for block in sorted(blocks, key=lambda b: b.t_last):
        fb.add(block)
        parts.append(fb.take())
    return Frames.join(parts), fb.accel.window(-np.inf, np.inf)


class NominalModelEstimator:
    """The nominal model as an estimator: settings in the constructor, ``fit(runs)`` → self.

    Shaped as scikit-learn's estimators are. The hyperparameters are given to the constructor
    and kept as given: ``settings``, the Z-tests' settings (their slope window is the span the
    slope spreads are measured over), and ``settle``, the seconds at the start of each run the
    current fit skips (the servo's first transient). :meth:`fit` learns from nominal runs and
    returns the estimator, with what it learnt in attributes ending in ``_``: ``current_``,
    ``thermal_``, ``thermal_measured_``, ``load_force_``, ``vibration_``, ``sigma_``,
    ``slope_sigma_``, and ``model_``, the :class:`~.models.NominalModel` a diagnoser takes
    and :meth:`save` writes.
    """

    def __init__(self, settings: DetectionSettings | None = None, settle: float = 1.0) -> None:
        self.settings = settings
        self.settle = settle

    def fit(self, runs: list[Run], groups: list[str] | None = None,
            source: list[str] | None = None) -> NominalModelEstimator:
        """Fit the model to nominal ``runs``; returns the estimator.

        ``groups`` labels each run's kind (``lab``, ``flight``): a channel's spread is then the
        widest of the groups' (each group's RMS deviation from the pooled centre), since pooled,
        the many quiet windows of one kind narrowed the spread the other kind needs — the
        temperature slopes of slowly heating flights narrowed the lab's by 15 %, and a lab
        thermocouple bias read as a drift. ``source`` names the runs in the saved model.
        """
        if not runs:
            raise ValueError("fit needs at least one nominal run")
        if groups is not None and len(groups) != len(runs):
            raise ValueError(f"{len(groups)} group labels for {len(runs)} runs")
        s = self.settings or DetectionSettings()
        frames = [fr for fr, _ in runs]
        dt = float(np.median(np.diff(frames[0].t)))
        model = NominalModel(source=list(source or []))
        model.current = [float(c) for c in fit_current(frames, dt, self.settle)]
        model.load_force = [float(g) for g in fit_load_force(frames, dt, self.settle)]
        predicted, measured, estimated = [], [], []
        for fr in frames:
            v, a = kinematics(fr["position"], dt)
            predicted.append(model.predict_current(v, a, fr["load"], force_rate(fr["load"], dt)))
            measured.append(fr["current"])
            estimated.append(model.predict_load(fr["load_current"], fr["load_position"], dt, a))
        model.thermal = fit_thermal(frames, dt, predicted)
        model.thermal_measured = fit_thermal(frames, dt, measured, model.thermal, estimated)
        model.vibration = fit_vibration(frames, [acc for _, acc in runs])
        for which in (1, 2):
            _noise(model, which, frames, s, groups or ["all"] * len(frames))
        self.model_ = model
        self.current_ = model.current
        self.thermal_ = model.thermal
        self.thermal_measured_ = model.thermal_measured
        self.load_force_ = model.load_force
        self.vibration_ = model.vibration
        self.sigma_ = model.sigma
        self.slope_sigma_ = model.slope_sigma
        return self

    def save(self, path: str | Path) -> None:
        """Write the fitted model as JSON (what :meth:`NominalModel.load` reads)."""
        self.model_.save(path)


#: Channels whose nominal spread is fitted as a part at no load and a part proportional to
#: the load (``ztest.spread``): the current offset, where the torque constant's spread from
#: article to article (about 1 %) becomes 1 % of the load's current, 0.03 A at 70 lb, while
#: at no load the offsets of nominal windows spread by 0.004 A. Against one pooled figure
#: (0.032 A) a 0.04 A offset at a light load, a 30 % gain error on the 0.14 A that holds
#: 3 lb, passed unseen.
LOAD_SCALED = ("current_offset",)
#: Channels whose centre and spread are also fitted against the window's agility (its RMS
#: acceleration, ``Window.agility``): the current residual's unexplained energy, which on
#: nominal lab windows (0.1–0.2 m/s²) sat at 0.12 A and on nominal flight windows (up to
#: 1 m/s²) reached 0.22 A — 12 σ of the lab's spread, a false "motor current sensor scaling"
#: on every healthy flight; and its offset and friction parts, which a hard manoeuvre moves
#: by 5 σ of their lab spread (one healthy flight in 60).
AGILITY_SCALED = ("current_offset", "current_friction", "current_shape")


def _widest(values: np.ndarray, labels: np.ndarray, centre: float) -> float:
    """The widest group's RMS deviation from ``centre`` (groups of at least 20 values)."""
    spreads = [float(np.sqrt(np.mean((values[labels == g] - centre) ** 2)))
               for g in np.unique(labels) if np.sum(labels == g) >= 20]
    return max(spreads) if spreads else float(np.sqrt(np.mean((values - centre) ** 2)))


def _noise(model: NominalModel, which: int, frames: list[Frames], s: DetectionSettings,
           groups: list[str]) -> None:
    values: dict[str, list[float]] = {c: [] for c in CHANNELS[which]}
    labels: dict[str, list[str]] = {c: [] for c in CHANNELS[which]}
    slope_labels: dict[str, list[str]] = {c: [] for c in CHANNELS[which]}
    loads: dict[str, list[float]] = {c: [] for c in CHANNELS[which]}
    agility: dict[str, list[float]] = {c: [] for c in CHANNELS[which]}
    slopes: dict[str, list[float]] = {c: [] for c in CHANNELS[which]}
    for fr, group in zip(frames, groups, strict=True):
        windows = ResidualGenerator(model, which, float(np.median(np.diff(fr.t)))).add(fr)
        t = np.array([w.t1 for w in windows])
        load = np.array([w.load for w in windows])
        agile = np.array([w.agility for w in windows])
        for c in CHANNELS[which]:
            v = np.array([w.values.get(c, np.nan) for w in windows])
            values[c] += list(v[np.isfinite(v)])
            labels[c] += [group] * int(np.isfinite(v).sum())
            loads[c] += list(load[np.isfinite(v)])
            agility[c] += list(agile[np.isfinite(v)])
            n = round(s.slope_window / 0.5) + 1
            for k in range(0, max(0, len(v) - n), 2):
                seg, ts = v[k:k + n], t[k:k + n]
                if np.isfinite(seg).all():
                    slopes[c].append(float(np.polyfit(ts - ts[0], seg, 1)[0]))
                    slope_labels[c].append(group)
    for c in CHANNELS[which]:
        arr = np.asarray(values[c])
        if arr.size:
            model.sigma[f"m{which}.{c}.centre"] = float(np.mean(arr))
            model.sigma[f"m{which}.{c}"] = _widest(arr, np.asarray(labels[c]), float(np.mean(arr)))
            deviation = arr - np.mean(arr)
            factors = []
            if c in AGILITY_SCALED:
                a = np.asarray(agility[c])
                X = np.column_stack([np.ones_like(a), a])
                (c0, c1), *_ = np.linalg.lstsq(X, arr, rcond=None)
                model.sigma[f"m{which}.{c}.centre"] = float(c0)
                model.sigma[f"m{which}.{c}.centre_per_agility"] = float(c1)
                deviation = arr - X @ np.array([c0, c1])
            if c in LOAD_SCALED:
                factors.append(("per_newton", np.asarray(loads[c])))
            if c in AGILITY_SCALED:
                factors.append(("per_agility", np.asarray(agility[c])))
            if factors:
                sigma, kappas = scaled_spread(deviation, [f for _, f in factors])
                model.sigma[f"m{which}.{c}"] = sigma
                for (name, _), kappa in zip(factors, kappas, strict=True):
                    model.sigma[f"m{which}.{c}.{name}"] = kappa
        if slopes[c]:
            sl = np.asarray(slopes[c])
            model.slope_sigma[f"m{which}.{c}"] = _widest(sl, np.asarray(slope_labels[c]),
                                                         float(np.mean(sl)))


def load_spread(deviation: np.ndarray, load: np.ndarray) -> tuple[float, float]:
    """σ₀ and κ of a spread σ² = σ₀² + (κ·|F|)² (see :func:`scaled_spread`)."""
    sigma, (kappa,) = scaled_spread(deviation, [load])
    return sigma, kappa


def scaled_spread(deviation: np.ndarray, factors: list[np.ndarray]) -> tuple[float, list[float]]:
    """σ₀ and κ₁… of a spread σ² = σ₀² + Σ (κⱼ·xⱼ)² by maximum likelihood.

    On nominal windows' deviations from their centre and what the spread grows with (their mean load
    |F| in N, their agility in m/s²), each independent of the others.
    """
    d2 = deviation ** 2
    x2 = [f ** 2 for f in factors]

    def nll(theta: np.ndarray) -> float:
        var = np.exp(2 * theta[0]) + sum(np.exp(2 * t) * x for t, x in
                                          zip(theta[1:], x2, strict=True))
        return float(np.sum(np.log(var) + d2 / var))

    scale = float(np.sqrt(np.mean(d2))) or 1e-9
    start = np.log([scale, *(scale / max(float(np.mean(np.abs(f))), 1e-3) for f in factors)])
    fit = minimize(nll, start, method="Nelder-Mead",
                   options={"xatol": 1e-4, "fatol": 1e-6, "maxiter": 2000})
    sigma, *kappas = np.exp(fit.x)
    return float(sigma), [float(k) for k in kappas]
