"""Electromagnetic interference on the stand's analog lines: what real wiring picks up.

Mains at its fundamental and third harmonic, the PWM amplifiers' switching (sampled as the
input samples it: a 16 kHz tone reads as its alias at a 20 kHz scan clock, since a 6259 has
no anti-alias filter, and at the Galil's 1024 Hz servo sampling of its analog inputs), and
single-sample spikes from relays and contactors. All lines of a rack share the sources, so
they share the pickup's phase and its spikes; a thermocouple input, differential and
filtered, keeps only a fraction of it (the environment's ``thermocouple_pickup``). The DAQ
cards (:mod:`emulators.ni6259.card`) and the Galil's current-monitor inputs
(:mod:`emulators.plant.stand`) each have a pickup of their own: other cables, other phases.
"""

from __future__ import annotations

import math

import numpy as np

from emulators.plant.parameters import EnvironmentParameters

TWO_PI = 2.0 * math.pi


class Pickup:
    """The interference one card reads, in volts at its terminals, as a function of time."""

    def __init__(self, env: EnvironmentParameters, rng: np.random.Generator) -> None:
        self.env = env
        self.rng = rng
        self.active = any((env.mains, env.mains_harmonic, env.switching, env.spike))
        # the sources' phases at stand time zero: where the mains and the amplifiers were
        self._phases = rng.uniform(0.0, TWO_PI, 3) if self.active else np.zeros(3)

    def volts(self, times: np.ndarray, rate: float) -> np.ndarray:
        """The pickup at each scan time (an empty array when the environment has none)."""
        if not self.active:
            return np.zeros(0)
        e, ph = self.env, self._phases
        w = TWO_PI * e.mains_hz
        out = e.mains * np.sin(w * times + ph[0])
        if e.mains_harmonic:
            out += e.mains_harmonic * np.sin(3.0 * w * times + ph[1])
        if e.switching:
            out += e.switching * np.sin(TWO_PI * e.switching_hz * times + ph[2])
        if e.spike and e.spike_rate and rate > 0:
            hits = self.rng.random(times.size) < e.spike_rate / rate
            if hits.any():
                out[hits] += e.spike * self.rng.choice((-1.0, 1.0), int(hits.sum()))
        return out


__all__ = ["Pickup"]
