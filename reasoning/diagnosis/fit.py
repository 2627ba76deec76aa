"""``fit``: the nominal model from nominal runs — parameters, then the noise of every test.

The parameters come first (current and thermal models by least squares, the healthy
vibration energy), then every nominal run goes through the residual generator once more and
the spread of each channel's window statistic, and of its trend over the slope window, is
what the Z-tests compare against. Nominal runs of every profile shape and load the
diagnoser will see belong in the set: the spread is where the model's own errors go.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from drivers.streams import SampleBlock

from .frames import FrameBuilder, Frames, Wiring
from .models import NominalModel, fit_current, fit_thermal, fit_vibration, kinematics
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


def fit(runs: list[Run], settings: DetectionSettings | None = None,
        source: list[str] | None = None) -> NominalModel:
    if not runs:
        raise ValueError("fit needs at least one nominal run")
    s = settings or DetectionSettings()
    frames = [fr for fr, _ in runs]
    dt = float(np.median(np.diff(frames[0].t)))
    model = NominalModel(source=list(source or []))
    model.current = [float(c) for c in fit_current(frames, dt)]
    predicted, measured = [], []
    for fr in frames:
        v, a = kinematics(fr["position"], dt)
        predicted.append(model.predict_current(v, a, fr["load"]))
        measured.append(fr["current"])
    model.thermal = fit_thermal(frames, dt, predicted)
    model.thermal_measured = fit_thermal(frames, dt, measured, model.thermal)
    model.vibration = fit_vibration(frames, [acc for _, acc in runs])
    for which in (1, 2):
        _noise(model, which, frames, s)
    return model


def _noise(model: NominalModel, which: int, frames: list[Frames], s: DetectionSettings) -> None:
    values: dict[str, list[float]] = {c: [] for c in CHANNELS[which]}
    slopes: dict[str, list[float]] = {c: [] for c in CHANNELS[which]}
    for fr in frames:
        windows = ResidualGenerator(model, which, float(np.median(np.diff(fr.t)))).add(fr)
        t = np.array([w.t1 for w in windows])
        for c in CHANNELS[which]:
            v = np.array([w.values.get(c, np.nan) for w in windows])
            values[c] += list(v[np.isfinite(v)])
            n = round(s.slope_window / 0.5) + 1
            for k in range(0, max(0, len(v) - n), 2):
                seg, ts = v[k:k + n], t[k:k + n]
                if np.isfinite(seg).all():
                    slopes[c].append(float(np.polyfit(ts - ts[0], seg, 1)[0]))
    for c in CHANNELS[which]:
        arr = np.asarray(values[c])
        if arr.size:
            model.sigma[f"m{which}.{c}.centre"] = float(np.mean(arr))
            model.sigma[f"m{which}.{c}"] = float(np.std(arr))
        if slopes[c]:
            model.slope_sigma[f"m{which}.{c}"] = float(np.std(slopes[c]))
