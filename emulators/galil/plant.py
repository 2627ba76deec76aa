"""The axis interface between the Galil emulator's servo and whatever it drives.

Each servo sample the servo hands every axis's command voltage (``TT``) to the hardware and
reads back encoder counts, limit and home switches; the host reads the analog inputs. A
plant runs those samples itself (:meth:`AxisPlant.run_samples`): in lockstep the servo and
the physics are one loop, and compiled as one (numba) it costs a fraction of a Python call
per sample. The emulator ships a small built-in plant (one inertia with viscous friction per
axis) so it runs alone; the stand physics (``emulators.plant``) implements the same protocol,
which is how the stand replaces it without touching the controller.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numba import njit

from drivers.galil import record as record_layout
from drivers.numba_cache import depends_on

from . import servo

depends_on(__file__, servo, record_layout)


class AxisPlant(Protocol):
    """What the controller's servo loop sees of the hardware behind its axes."""

    n_axes: int

    def run_samples(self, axes: np.ndarray, axis_history: np.ndarray, n: int, dt: float,
                    first_sample: int, record_every: int, records: np.ndarray,
                    monitors: np.ndarray) -> int:
        """Run ``n`` servo samples of :func:`servo.sample` on ``axes`` against this plant.

        Every ``record_every`` samples (counting from ``first_sample``; 0 = never) store the
        axes' record fields (:func:`servo.record_all`) in ``records[m]`` and the time and
        each axis's monitored current in ``monitors[m]``; return how many records were taken.
        """

    def monitor_volts(self, amps: np.ndarray, times: np.ndarray) -> np.ndarray:
        """Analog inputs 1–3 (the current monitors), volts, for motor currents ``amps``.

        ``amps`` is samples × axes at ``times``: what the records of those samples carry.
        """

    def analog_input(self, channel: int) -> float:
        """Analog input 1–8 now, volts."""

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


_MECHANICS = ("inertia", "viscous", "torque_constant", "amplifier_gain", "counts_per_rev",
              "forward_limit", "reverse_limit", "home_position")
BUILTIN_STATE = np.dtype([(name, np.float64) for name in _MECHANICS]
                         + [("angle", np.float64), ("speed", np.float64),
                            ("current", np.float64)])


@njit(cache=True)
def _run_builtin(plant, axes, axis_history, n, dt, first_sample, record_every, records,
                 monitors):
    volts = np.zeros(plant.size)
    m = 0
    for j in range(n):
        servo.gear(axes)
        for k in range(plant.size):
            p = plant[k]
            c = p.angle * p.counts_per_rev / (2 * math.pi)
            enc = math.floor(c + 0.5)
            volts[k] = servo.sample(axes[k], axis_history[k], dt, enc, enc,
                                    c >= p.forward_limit, c <= p.reverse_limit,
                                    c < p.home_position)
        for k in range(plant.size):
            p = plant[k]
            i = p.amplifier_gain * volts[k]
            p.current = i
            # Semi-implicit Euler: exact enough at the servo rate and unconditionally
            # stable for the viscous term.
            p.speed = (p.speed + dt * p.torque_constant * i / p.inertia) / (
                1 + dt * p.viscous / p.inertia)
            p.angle += p.speed * dt
        number = first_sample + j + 1
        if record_every and number % record_every == 0:
            servo.record_all(axes, records[m])
            for k in range(plant.size):
                monitors[m, 1 + k] = plant[k].current
            m += 1
    return m


class BuiltinAxisPlant:
    """Independent rigid axes; enough physics for the servo, profiler and limits."""

    def __init__(self, n_axes: int = 3, mechanics: AxisMechanics | None = None) -> None:
        self.n_axes = n_axes
        m = mechanics or AxisMechanics()
        self.state = np.zeros(n_axes, BUILTIN_STATE)
        for name in _MECHANICS:
            self.state[name] = getattr(m, name)
        self.inputs = 0xFF  # inputs float high
        self.outputs = 0

    def configure(self, axis: int, **mechanics: float) -> None:
        """Change one axis's :class:`AxisMechanics` (``forward_limit=8000``, …)."""
        for name, value in mechanics.items():
            if name not in _MECHANICS:
                raise TypeError(f"no axis mechanics {name!r}: one of {_MECHANICS}")
            self.state[axis][name] = value

    def run_samples(self, axes, axis_history, n, dt, first_sample, record_every, records,
                    monitors) -> int:
        """The controller's servo on the built-in axis model for ``n`` samples (compiled)."""
        return _run_builtin(self.state, axes, axis_history, n, dt, first_sample,
                            record_every, records, monitors)

    def monitor_volts(self, amps: np.ndarray, times: np.ndarray) -> np.ndarray:
        """The current monitors' volts: 1 V/A, clamped to ±10 V."""
        return np.clip(amps, -10.0, 10.0)  # current monitor on AN1..3, 1 V/A

    def analog_input(self, channel: int) -> float:
        """An analog input's volts: the axis currents on AN1–3."""
        if 1 <= channel <= self.n_axes:
            return max(-10.0, min(10.0, self.state["current"][channel - 1].item()))
        return 0.0

    def digital_inputs(self) -> int:
        """The digital inputs."""
        return self.inputs

    def set_outputs(self, bits: int) -> None:
        """The output bits."""
        self.outputs = bits
