"""Motion and load profiles for the test actuator, as functions of stand time.

The paper's diagnostic and run-to-failure shapes.

A profile gives the test actuator's position (m from mid-stroke) and whether it is in its
motion or its cooldown phase; the load follows the duty cycle (applied while moving, released
in cooldown), as in the paper's run-to-failure experiments.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

SHAPES = ("sine", "trapezoid", "triangle", "sweep", "hold")


@runtime_checkable
class MotionProfile(Protocol):
    """What the loop and the reasoning ask of a profile, whatever makes it.

    The paper's shapes (:class:`Profile`), a logged flight, a live link.
    """

    shape: str
    duration: float  # s
    #: the motion-and-cooldown cycle the prognoser's covariance repeats (None: no rest)
    duty_period: float | None

    def position(self, t: float) -> float:
        """The test actuator's setpoint at stand time ``t`` (m from mid-stroke)."""
        ...

    def force(self, t: float) -> float:
        """The load's setpoint at ``t`` (N, compressive positive)."""
        ...

    def moving(self, t: float) -> bool:
        """Whether ``t`` is in a motion phase (not a cooldown)."""
        ...


def duty_period(motion: float, cooldown: float) -> float | None:
    """The motion-and-cooldown cycle (s), or None for a profile that never rests.

    The period the prognoser's covariance repeats.
    """
    return motion + cooldown if motion > 0 and cooldown > 0 else None


@dataclass(frozen=True)
class Profile:
    """One of the paper's shapes: amplitude, frequency, duty cycle and load."""
    shape: str = "sine"
    amplitude: float = 0.040  # m (80 mm peak to peak)
    frequency: float = 0.25  # Hz (the sweep's start)
    frequency_end: float = 0.5  # Hz, the sweep's end
    sweep_period: float = 20.0  # s
    motion: float = 30.0  # s of motion per cycle (0 = always moving)
    cooldown: float = 15.0  # s of rest per cycle
    load: float = 0.0  # N, compressive (push) positive, applied while moving
    duration: float = 60.0  # s

    def __post_init__(self) -> None:
        if self.shape not in SHAPES:
            raise ValueError(f"profile shape {self.shape!r} is not one of {SHAPES}")
        if not 0 <= self.amplitude <= 0.05:
            raise ValueError("amplitude must be within the 100 mm stroke (0 … 0.05 m)")
        if self.frequency <= 0 or self.duration <= 0 or self.motion < 0 or self.cooldown < 0:
            raise ValueError("frequency and duration must be positive, phases not negative")

    @property
    def duty_period(self) -> float | None:
        """The motion-and-cooldown period (s), or None without a cooldown."""
        return duty_period(self.motion, self.cooldown)

    def moving(self, t: float) -> bool:
        """Whether the profile moves at stand time ``t`` (not in its cooldown)."""
        if self.motion == 0:
            return True
        return (t % (self.motion + self.cooldown)) < self.motion

    def position(self, t: float) -> float:
        """Setpoint at ``t`` (m); at rest (mid-stroke) during cooldown."""
        if not self.moving(t):
            return 0.0
        local = t if self.motion == 0 else t % (self.motion + self.cooldown)
        phase = (self.frequency * local) % 1.0
        a = self.amplitude
        if self.shape == "sine":
            return a * math.sin(2 * math.pi * phase)
        if self.shape == "triangle":
            return a * _triangle(phase)
        if self.shape == "trapezoid":
            return a * max(-1.0, min(1.0, 2.0 * _triangle(phase)))
        if self.shape == "sweep":
            tau = local % self.sweep_period
            k = (self.frequency_end - self.frequency) / self.sweep_period
            return a * math.sin(2 * math.pi * (self.frequency * tau + 0.5 * k * tau * tau))
        return 0.0

    def force(self, t: float) -> float:
        """Setpoint force (N) at stand time ``t``: the load while moving, none in cooldown."""
        return self.load if self.moving(t) else 0.0


def _triangle(phase: float) -> float:
    """−1…1 triangle starting at 0 going up (same zero crossings as the sine)."""
    x = (phase + 0.25) % 1.0
    return 4 * x - 1 if x < 0.5 else 3 - 4 * x
