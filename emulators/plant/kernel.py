"""The servo-with-plant kernel: the DMC-4030's servo sample closed on the stand's physics.

This is the one module that imports both the controller's servo (:mod:`emulators.galil.servo`)
and the stand's physics (:mod:`.physics`): the physics stays a model of the stand, the servo a
model of the controller, and the loop that runs them together at the servo rate lives here.
Compiled, because a lockstep run goes as fast as this loop; one call runs a whole stretch of
servo samples so the controller's Python is entered once per stretch, not once per sample.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from drivers.galil import record as record_layout
from drivers.numba_cache import depends_on
from emulators.galil import servo

from . import physics
from .physics import encoder, stand_step

depends_on(__file__, physics, servo, record_layout)


@njit(cache=True)
def run_samples(acts, s, faults, history, axes, axis_history, n: int, dt: float,
                first_sample: int, record_every: int, records, monitors) -> int:
    """``n`` servo samples of the controller on this stand; returns the records taken.

    Each sample every axis senses its actuator (encoder, stroke-end limit switches, home
    below mid-stroke), the servo computes its command voltage, and the stand steps. Every
    ``record_every`` samples (0: none) the axes' record fields go to ``records[m]`` and the
    stand time and three motor currents to ``monitors[m]``.
    """
    volts = np.zeros(3)
    m = 0
    for j in range(n):
        servo.gear(axes)
        for k in range(3):
            a = acts[k]
            raw = encoder(a)
            x = a.angle * a.metres_per_rad
            volts[k] = servo.sample(axes[k], axis_history[k], dt, raw, raw,
                                    x >= a.half_stroke, x <= -a.half_stroke, x < 0.0)
        stand_step(acts, s, faults, history, volts, dt)
        number = first_sample + j + 1
        if record_every and number % record_every == 0:
            servo.record_all(axes, records[m])
            monitors[m, 0] = s.t
            monitors[m, 1] = acts[0].current
            monitors[m, 2] = acts[1].current
            monitors[m, 3] = acts[2].current
            m += 1
    return m
