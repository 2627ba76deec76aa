"""The load actuator's force loop, for the bridge's runs and the calibration alike.

Feed-forward of the force and of the test actuator's motion, plus a small, clamped integral on the
load cell, through the load axis's torque command (``OF``).

Why feed-forward of the motion: the load axis has no servo gains (it holds force, not
position), and the torque its screw needs for a force depends on which way the test
actuator moves it. Driving the nut against the force takes ``F·lead/(2π η)``; back-driven
by the test actuator, the screw's own efficiency helps and ``F·lead·η/(2π)`` holds it, η²
of the other. A command that ignores the direction is right on one stroke and 1/η² (23 %
at η = 0.9) too strong on the other, and the integral cannot follow a reversal every two
seconds. So the command takes the direction from the test actuator's commanded velocity,
adds the load screw's Coulomb friction against that motion, and leaves the integral only
what the stand's figures do not know.

The setpoint moves at :attr:`ForceLoop.slew` and never steps: a step into the stiff
coupling is a shock for the load cell and a current spike the supervisor would trip on.
"""

from __future__ import annotations

from dataclasses import dataclass


def _clamp(value: float, limit: float) -> float:
    return max(-limit, min(limit, value))


@dataclass
class ForceLoop:
    """One load axis's loop; :meth:`command` once per control cycle of ``dt`` seconds."""

    volts_per_newton: float  # OF volts per newton at the nut, driving the force (the scale)
    dt: float  # s, the control cycle
    efficiency: float = 1.0  # the load screw's η: back-driven it needs η² of the command
    friction: float = 0.0  # N, the load actuator's Coulomb friction referred to the nut
    #: m/s of the test actuator over which the feed-forward blends from one stroke's to
    #: the other's (a reversal is a slow passage through zero, not a step)
    blend_speed: float = 0.002
    integral_gain: float = 4.0  # 1/s on the force error, in command volts
    integral_limit: float = 2.0  # V the integral may add or take
    slew: float = 500.0  # N/s the setpoint moves at
    output_limit: float = 9.99  # V, the DMC-4030's torque command range
    setpoint: float = 0.0  # N, where the slewed setpoint is now
    integral: float = 0.0  # V

    def reset(self) -> None:
        """A new coupling engages at zero force."""
        self.setpoint = self.integral = 0.0

    def feed_forward(self, force: float, velocity: float) -> float:
        """OF volts that hold ``force`` N while the test actuator moves at ``velocity`` m/s.

        Positive velocity extends it, into a push load. The load nut moves the other way: a push
        load is back-driven while the test actuator extends and driven while it retracts.
        """
        drive = -velocity  # the load nut's velocity, in the sense that pushes the load
        share = _clamp(drive / self.blend_speed, 1.0) if self.blend_speed > 0 else (
            1.0 if drive > 0 else -1.0 if drive < 0 else 0.0)
        # driven (force and nut motion agree): 1; back-driven: η²; blended through zero
        driven = share if force >= 0 else -share
        gain = 1.0 + (1.0 - self.efficiency ** 2) * (min(driven, 0.0))
        return (force * gain + self.friction * share) * self.volts_per_newton

    def command(self, target: float, measured: float, velocity: float = 0.0) -> float:
        """The OF volts for this cycle, toward ``target`` N.

        With ``measured`` N on the cell, the test actuator commanded at ``velocity`` m/s.
        """
        self.setpoint += _clamp(target - self.setpoint, self.slew * self.dt)
        error = self.setpoint - measured
        self.integral = _clamp(self.integral
                               + self.integral_gain * error * self.volts_per_newton * self.dt,
                               self.integral_limit)
        if not self.setpoint and not measured:
            return 0.0  # nothing asked and nothing felt: no torque at all
        return _clamp(self.feed_forward(self.setpoint, velocity) + self.integral,
                      self.output_limit)
