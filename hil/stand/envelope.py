"""The test actuator's operating region at 100 % duty (the paper's Fig. 10), and a profile in it.

The paper picked its run-to-failure profiles inside the manufacturer's performance diagram
for a 100 % duty cycle: a healthy actuator runs them indefinitely, so only the injected fault
ends the run. The diagram has two bounds, both from the motor's datasheet figures in the stand
file's ``[actuator]`` table:

* the voltage line: at a force the motor needs a current, and at a speed its back-EMF plus
  that current through the hot winding must stay within the bus voltage;
* the continuous current: the current's RMS over the profile's duty cycle (motion and
  cooldown) must not pass the rated continuous current, the one whose copper loss holds the
  winding at its insulation's limit.

The current at each instant is the load's torque through the screw (driving: divided by the
screw's efficiency; back-driven by the load: multiplied by it), the rotor's inertia, and its
viscous and Coulomb friction, over the torque constant.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hil.scenario.stand import ActuatorRating
from hil.stand.profiles import MotionProfile

#: Samples per second the profile is judged at: every reversal of the paper's shapes is
#: resolved, and a cycle of the run-to-failure profile is 4 500 points.
RATE = 100.0


@dataclass(frozen=True)
class Operating:
    """Where a profile runs the actuator: its worst point on the voltage line, its RMS current."""

    rms_current: float  # A over the judged span (one duty cycle, or the whole profile)
    peak_current: float  # A
    peak_speed: float  # m/s
    voltage_margin: float  # V left at the worst instant (negative: beyond the line)
    continuous_current: float  # A, the rating the RMS is held against

    @property
    def inside(self) -> bool:
        """Whether the profile lies inside the 100 % duty region."""
        return self.voltage_margin >= 0.0 and self.rms_current <= self.continuous_current

    def problems(self) -> list[str]:
        """What puts the profile outside, in words (empty: inside)."""
        out = []
        if self.voltage_margin < 0.0:
            out.append(f"at {self.peak_speed * 1e3:.0f} mm/s the motor needs "
                       f"{-self.voltage_margin:.1f} V more than the bus gives")
        if self.rms_current > self.continuous_current:
            out.append(f"its RMS current of {self.rms_current:.2f} A over the duty cycle is past "
                       f"the {self.continuous_current:.2f} A the motor carries continuously")
        return out


def operating_point(profile: MotionProfile, rating: ActuatorRating) -> Operating:
    """The profile's current and voltage needs, over one duty cycle (or all of it)."""
    span = profile.duty_period or profile.duration
    span = min(span, profile.duration)
    t = np.arange(0.0, span, 1.0 / RATE)
    x = np.array([profile.position(s) for s in t])
    force = np.array([profile.force(s) for s in t])
    v = np.gradient(x, t)
    a = np.gradient(v, t)
    rad_per_m = 2.0 * math.pi / rating.lead
    omega = v * rad_per_m
    screw = force / rad_per_m  # N·m the load puts on the screw
    # the motor drives the load where the load opposes the motion, and is driven by it
    # where it aids: a push load (positive) opposes extension (positive velocity)
    driving = screw * np.sign(v) >= 0.0
    torque = (np.where(driving, screw / rating.efficiency, screw * rating.efficiency)
              + rating.inertia * a * rad_per_m + rating.viscous * omega
              + rating.coulomb * np.sign(omega))
    current = torque / rating.torque_constant
    hot = rating.resistance * (1.0 + rating.resistance_tempco
                               * (rating.insulation_temperature - 25.0))
    needed = rating.torque_constant * np.abs(omega) + np.abs(current) * hot
    return Operating(rms_current=float(np.sqrt(np.mean(current ** 2))),
                     peak_current=float(np.max(np.abs(current))),
                     peak_speed=float(np.max(np.abs(v))),
                     voltage_margin=float(rating.bus_voltage - np.max(needed)),
                     continuous_current=rating.continuous_current)
