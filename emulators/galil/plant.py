"""The axis interface between the Galil emulator's servo and whatever it drives.

Each servo sample the controller hands every axis its command voltage (``TT``) and reads back
encoder counts, limit and home switches, and the analog inputs. The emulator ships a small
built-in plant (one inertia with viscous friction per axis) so it runs alone; the stand
physics (``emulators.plant``) implements the same :class:`AxisPlant` protocol, which is how
the stand replaces it without touching the controller.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol


class AxisPlant(Protocol):
    """What the controller's servo loop sees of the hardware behind its axes."""

    n_axes: int

    def step(self, volts: list[float], dt: float) -> None:
        """Apply each axis's command voltage for ``dt`` seconds."""

    def sense(self, axis: int) -> tuple[int, int, bool, bool, bool]:
        """Everything the servo reads each sample: (encoder, aux encoder, forward limit,
        reverse limit, home), in one call because it is made a thousand times a second."""

    def encoder(self, axis: int) -> int:
        """Main encoder, quadrature counts."""

    def aux_encoder(self, axis: int) -> int:
        """Auxiliary (dual) encoder, counts."""

    def limit_switches(self, axis: int) -> tuple[bool, bool]:
        """(forward active, reverse active)."""

    def home_switch(self, axis: int) -> bool:
        """Home input active."""

    def analog_input(self, channel: int) -> float:
        """Analog input 1–8, volts."""

    def digital_inputs(self) -> int:
        """Inputs 1–8 as a bit field (bit 0 = input 1), 1 = high."""

    def set_outputs(self, bits: int) -> None:
        """Digital outputs 1–8 changed (bit 0 = output 1)."""


@dataclass
class AxisMechanics:
    """A brushless servo on an amplifier: inertia, viscous friction, torque constant.

    Defaults are of the order of a small ball-screw actuator on a Galil AMP-43040 (1 A/V):
    the factory gains KP 6, KD 64 then give a well-damped loop (about 24 Hz, ζ ≈ 0.9).
    """

    inertia: float = 1.0e-5  # kg·m²
    viscous: float = 3.0e-4  # N·m·s/rad
    torque_constant: float = 0.05  # N·m/A
    amplifier_gain: float = 1.0  # A/V
    counts_per_rev: float = 4000.0  # 1000-line encoder in quadrature
    forward_limit: float = math.inf  # counts at which the forward switch trips
    reverse_limit: float = -math.inf
    home_position: float = 0.0  # home input is active below this position


class BuiltinAxisPlant:
    """Independent rigid axes; enough physics for the servo, profiler and limits."""

    def __init__(self, n_axes: int = 3, mechanics: AxisMechanics | None = None) -> None:
        self.n_axes = n_axes
        self.axes = [mechanics or AxisMechanics() for _ in range(n_axes)]
        self.angle = [0.0] * n_axes  # rad
        self.speed = [0.0] * n_axes  # rad/s
        self.current = [0.0] * n_axes  # A
        self.analog = [0.0] * 8
        self.inputs = 0xFF  # inputs float high
        self.outputs = 0

    def step(self, volts: list[float], dt: float) -> None:
        for k in range(self.n_axes):
            m = self.axes[k]
            i = m.amplifier_gain * volts[k]
            self.current[k] = i
            w = self.speed[k]
            # Semi-implicit Euler: exact enough at the servo rate and unconditionally stable
            # for the viscous term.
            w = (w + dt * m.torque_constant * i / m.inertia) / (1 + dt * m.viscous / m.inertia)
            self.speed[k] = w
            self.angle[k] += w * dt
            self.analog[k] = max(-10.0, min(10.0, i))  # current monitor on AN1..3, 1 V/A

    def _counts(self, axis: int) -> float:
        return self.angle[axis] * self.axes[axis].counts_per_rev / (2 * math.pi)

    def encoder(self, axis: int) -> int:
        return math.floor(self._counts(axis) + 0.5)

    def sense(self, axis: int) -> tuple[int, int, bool, bool, bool]:
        c = self._counts(axis)
        m = self.axes[axis]
        enc = math.floor(c + 0.5)
        return enc, enc, c >= m.forward_limit, c <= m.reverse_limit, c < m.home_position

    def aux_encoder(self, axis: int) -> int:
        return self.encoder(axis)

    def limit_switches(self, axis: int) -> tuple[bool, bool]:
        c = self._counts(axis)
        m = self.axes[axis]
        return c >= m.forward_limit, c <= m.reverse_limit

    def home_switch(self, axis: int) -> bool:
        return self._counts(axis) < self.axes[axis].home_position

    def analog_input(self, channel: int) -> float:
        return self.analog[channel - 1]

    def digital_inputs(self) -> int:
        return self.inputs

    def set_outputs(self, bits: int) -> None:
        self.outputs = bits

    def define_position(self, axis: int, counts: float) -> None:
        """Move the encoder origin (DP on the controller redefines the count)."""
        self.angle[axis] = counts * 2 * math.pi / self.axes[axis].counts_per_rev
