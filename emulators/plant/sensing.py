"""What the DAQ cards' sensors read between servo samples, compiled.

Why compiled: a card scan asks for a handful of sensors at a few to a thousand instants, a
hundred and twenty times a stand second; as numpy calls on such short arrays the call
overheads, not the arithmetic, were most of a card's cost. The readings are interpolated
in the stand's history ring (:data:`~.physics.TRACKS`) at the scan times; the noise is
drawn by the stand's numpy generator beforehand, in the order the sensors are listed, so a
seed gives the same readings whatever computes them.

Sensors: the load cell (coupling force, N), thermocouples (°C, the node they touch), and
the nut accelerometers (g): the ball-pass vibration of the screw, stronger with speed and
with the load it carries, weaker where a jam has the balls skid instead of roll, plus a
decaying ring at the nut resonance at each ball pass over a spall.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .parameters import NoiseParameters, VibrationParameters
from .physics import TRACKS

TWO_PI = 2.0 * math.pi
#: Sensor kinds (the readings kernel's column 0 of each sensor's plan).
TRACK, VIBRATION = range(2)
_COLUMN = {name: k for k, name in enumerate(TRACKS)}
ROLES = ("nominal", "faulty", "load")


def plan(sensor: str, noise: NoiseParameters, vibration: VibrationParameters,
         structure: float = 0.0) -> tuple[tuple[int, int, int, int, int], float]:
    """How :func:`readings` computes ``sensor``.

    ((kind, track or speed column, phase column, spall column, jam column), its noise σ); a
    ``KeyError`` names a sensor the stand does not have. ``structure``: g rms of broadband
    structure-borne vibration, which an accelerometer reads on top of its own noise (the two are
    independent: their variances add).
    """
    if sensor == "load_cell":
        return (TRACK, _COLUMN["force"], 0, 0, 0), noise.load_cell
    if sensor.startswith("tc_") and sensor in _COLUMN:
        return (TRACK, _COLUMN[sensor], 0, 0, 0), noise.thermocouple
    role = sensor[len("accel_"):]
    if sensor.startswith("accel_") and f"speed_{role}" in _COLUMN:
        return ((VIBRATION, _COLUMN[f"speed_{role}"], _COLUMN[f"phase_{role}"],
                 _COLUMN[f"spall_{role}"], _COLUMN[f"jam_{role}"]),
                math.hypot(vibration.noise, structure))
    raise KeyError(f"no DAQ sensor {sensor!r}")


@njit(cache=True)
def readings(window, times, plans, sigmas, coupled, noise, vibration, tones, out) -> None:
    """Each planned sensor's reading at ``times`` into ``out[s]``, with its noise.

    Plus ``sigmas[s]·noise[s]`` (``noise`` empty: noise-free). ``coupled[s]``: the accelerometer's
    actuator carries the load. ``vibration``: gain, balls per turn, spall impulse, spall decay,
    resonance, noise, jam half, skid energy. ``tones``: the structure's tones every
    accelerometer also reads, rows of (ω, g, phase); each accelerometer sits elsewhere on the
    frame, so each sees its own phase.
    """
    ts = window[:, 0]
    # (vibration[5], the accelerometers' noise, comes with each one's plan as its σ)
    gain, balls, impulse, decay, resonance = (
        vibration[0], vibration[1], vibration[2], vibration[3], vibration[4])
    jam_half, skid_energy = vibration[6], vibration[7]
    noisy = noise.shape[0] > 0
    for s in range(plans.shape[0]):
        kind, column = plans[s, 0], plans[s, 1]
        if kind == TRACK:
            values = np.interp(times, ts, window[:, column])
            if noisy:
                values += sigmas[s] * noise[s]
            out[s] = values
            continue
        speed = np.interp(times, ts, window[:, column])
        phase = np.interp(times, ts, window[:, plans[s, 2]])
        revs = np.abs(speed) / TWO_PI
        if coupled[s]:
            force = np.interp(times, ts, window[:, 1])
            amplitude = gain * revs * np.sqrt(1.0 + np.abs(force) / 100.0)
        else:
            amplitude = gain * revs
        if window[:, plans[s, 4]].any():  # (the window's few rows, not the scan's samples)
            jam = np.interp(times, ts, window[:, plans[s, 4]])
            # the skidding part of the ball train: it grows with the jam and saturates
            skidding = jam / (jam + jam_half)
            amplitude = amplitude * np.sqrt(1.0 - skidding * (1.0 - skid_energy))
        angle = TWO_PI * phase
        signal = amplitude * (np.sin(angle) + 0.3 * np.sin(2 * angle + 0.7))
        spall = np.interp(times, ts, window[:, plans[s, 3]])
        if spall.any():
            pass_rate = np.maximum(balls * revs, 1e-3)
            since = (phase - np.floor(phase)) / pass_rate  # s since the last ball pass
            burst = np.exp(-since / decay) * np.sin(TWO_PI * resonance * since)
            signal = signal + spall * impulse * burst * np.minimum(revs / 5.0, 1.0)
        for k in range(tones.shape[0]):
            signal = signal + tones[k, 1] * np.sin(tones[k, 0] * times + tones[k, 2] + 1.3 * s)
        if noisy:
            signal = signal + sigmas[s] * noise[s]
        out[s] = signal
