"""Detection and symbols: windowed Z-tests on the residual channels, against nominal noise.

A channel deviates when its window statistic leaves the nominal spread by more than ``z``
standard deviations in ``persist`` consecutive windows (one noisy window is not a fault). Its
magnitude symbol is the sign of the deviation (``+``/``−``; ``X`` for an energy channel), its
slope symbol the sign of the trend of the statistic over the ``slope_window`` seconds that
follow, tested the same way against the spread of that trend on nominal data. A sensor whose
reading does not change at all for W_stuck (``residuals.W_FLAT``, 1 s; while the command
moves, for the position) is stuck: the ``Z`` marker. One that reads its zero all that time
(``residuals.DEAD_LEVEL``; the position and the current while the command moves) is dead: the
``D`` marker. A dead encoder
is frozen as well; a stuck one holds a reading that is not its zero.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .residuals import ENERGY, LENGTH, Window


def spread(sigma: float, per_newton: float, load: float) -> float:
    """A channel's nominal spread at a window's mean load (N).

    Its spread at no load and a part proportional to the load, independent of each other (the
    current offset's: two articles' torque constants differ by about 1 %, and so do the currents
    they need to hold the same load).
    """
    return float(np.hypot(sigma, per_newton * load)) if per_newton else sigma


@dataclass(frozen=True)
class DetectionSettings:
    """The Z-tests' settings: threshold, persistence, slope window."""
    z: float = 5.0  # standard deviations of nominal spread
    persist: int = 2  # consecutive windows
    z_big: float = 30.0  # a deviation this large is confirmed by one window
    slope_window: float = 5.0  # s after a channel's symbol over which its slope is judged
    slope_z: float = 4.0


@dataclass
class Symbol:
    """A residual's symbol: its channel, when, magnitude and slope."""
    channel: str
    t: float  # when the symbol was confirmed
    magnitude: str  # "+", "-" or "X"
    slope: str | None = None  # "+", "-", "0" once judged
    values: list[tuple[float, float]] = field(default_factory=list)


class SymbolGenerator:
    """Turns windows into a detection, then confirmed symbols, slopes and stuck markers.

    Detection is the first channel to pass its test. The symbols that isolate are judged
    only on windows that begin after the detection: a window straddling an abrupt fault's
    step mixes before and after, and a 4 s current window can then show an offset as part
    friction, part unexplained energy. So each channel's symbol waits one window length.
    """

    def __init__(self, channels: tuple[str, ...], sigma: dict[str, float],
                 slope_sigma: dict[str, float], settings: DetectionSettings | None = None,
                 centre: dict[str, float] | None = None,
                 per_newton: dict[str, float] | None = None,
                 agile: dict[str, tuple[float, float]] | None = None) -> None:
        self.channels = channels
        self.sigma = sigma
        self.slope_sigma = slope_sigma
        self.centre = centre or {}
        #: a channel's spread that grows with the window's load: σ² = σ₀² + (κ·|F|)²
        self.per_newton = per_newton or {}
        #: a channel whose centre and spread grow with the window's agility (m/s² RMS):
        #: centre c₀ + c₁·a, spread σ² = σ_F² + (κ·a)²; (c₁, κ) by channel
        self.agile = agile or {}
        self.s = settings or DetectionSettings()
        self.detected: tuple[float, str, str] | None = None  # (t, channel, mark)
        self.symbols: dict[str, Symbol] = {}
        self.stuck: dict[str, float] = {}  # sensor → time the marker was set
        self.dead: dict[str, float] = {}  # sensor → time the D marker was set
        self._streak: dict[str, tuple[str, int]] = {}
        self._last: dict[str, str] = {}  # each channel's mark in the latest window

    def z_score(self, channel: str, value: float, load: float = 0.0,
                agility: float = 0.0) -> float:
        """The channel's Z-score at the window's load and agility."""
        sigma = spread(self.sigma.get(channel, 0.0), self.per_newton.get(channel, 0.0), load)
        centre = self.centre.get(channel, 0.0)
        if channel in self.agile:
            slope, kappa = self.agile[channel]
            centre += slope * agility
            sigma = float(np.hypot(sigma, kappa * agility))
        if not np.isfinite(value) or sigma <= 0:
            return 0.0
        return (value - centre) / sigma

    def _mark(self, channel: str, z: float) -> str:
        if channel in ENERGY:
            return "X" if z > self.s.z else ""
        return "+" if z > self.s.z else "-" if z < -self.s.z else ""

    def feed(self, w: Window, last: bool = False) -> list[tuple[str, object]]:
        """New facts from one window.

        ``("detection", (channel, mark))``, ``("symbol", Symbol)``, ``("slope", Symbol)`` and
        ``("stuck", sensor)`` and ``("dead", sensor)``.
        """
        news: list[tuple[str, object]] = []
        for c in self.channels:
            value = w.values.get(c, np.nan)
            if c in self.symbols:
                sym = self.symbols[c]
                if sym.slope is None and np.isfinite(value):
                    sym.values.append((w.t1, value))
                    if w.t1 - sym.t >= self.s.slope_window:
                        sym.slope = self._slope(c, sym)
                        news.append(("slope", sym))
                continue
            z = self.z_score(c, value, w.load, w.agility)
            mark = self._mark(c, z)
            self._last[c] = mark
            if self.detected is not None and w.t1 < self.detected[0] + LENGTH.get(c, 1.0):
                continue  # this window still holds data from before the detection
            previous, n = self._streak.get(c, ("", 0))
            n = n + 1 if mark and mark == previous else (1 if mark else 0)
            self._streak[c] = (mark, n)
            # ``last``: the data ended early (a supervisor trip); this is all there will be
            confirmed = mark and (n >= self.s.persist or abs(z) >= self.s.z_big or last)
            if not confirmed:
                continue
            if self.detected is None:
                self.detected = (w.t1, c, mark)
                self._streak = {}  # every symbol is judged afresh on post-detection windows
                news.append(("detection", (c, mark)))
                continue
            sym = Symbol(c, w.t1, mark)
            self.symbols[c] = sym
            news.append(("symbol", sym))
        for sensor, flat in w.flat.items():
            if sensor in self.stuck:
                continue
            if sensor == "position" and not w.moving:
                continue  # a still actuator reads still: not evidence of a stuck sensor
            if flat:
                self.stuck[sensor] = w.t1
                news.append(("stuck", sensor))
        for sensor, dead in w.dead.items():
            if dead and sensor not in self.dead:
                self.dead[sensor] = w.t1
                news.append(("dead", sensor))
        return news

    def flush(self) -> list[tuple[str, object]]:
        """At the end of the data: symbols from the last window for channels still waiting.

        A run cut short by the supervisor leaves no clean window.
        """
        news: list[tuple[str, object]] = []
        if self.detected is None:
            return news
        for c in self.channels:
            if c not in self.symbols and self._last.get(c):
                sym = Symbol(c, self.detected[0], self._last[c])
                self.symbols[c] = sym
                news.append(("symbol", sym))
            known = self.symbols.get(c)
            if known is not None and known.slope is None and len(known.values) >= 3:
                span = known.values[-1][0] - known.values[0][0]
                if span >= 2.0:  # a shorter trend, judged against its larger nominal spread
                    known.slope = self._slope(c, known, (self.s.slope_window / span) ** 1.5)
                    news.append(("slope", known))
        return news

    def _slope(self, channel: str, sym: Symbol, widen: float = 1.0) -> str:
        t = np.array([p[0] for p in sym.values])
        v = np.array([p[1] for p in sym.values])
        if t.size < 3:
            return "0"
        slope = np.polyfit(t - t[0], v, 1)[0]
        sigma = self.slope_sigma.get(channel, 0.0) * widen
        if sigma <= 0:
            return "0"
        z = slope / sigma
        return "+" if z > self.s.slope_z else "-" if z < -self.s.slope_z else "0"
