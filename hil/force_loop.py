"""The load actuator's force loop: a PI law on the load cell through the load axis's torque
command (``OF``), the same for the bridge's runs and the stand's calibration.

Why feed-forward plus a small, clamped integral: the load axis has no servo gains (it holds
force, not position), so its command is the force the nut should feel, in volts, plus the
integral of what the load cell says is missing. The setpoint moves at :attr:`ForceLoop.slew`
and never steps: a step into the stiff coupling is a shock for the load cell and a current
spike the supervisor would trip on.
"""

from __future__ import annotations

from dataclasses import dataclass


def _clamp(value: float, limit: float) -> float:
    return max(-limit, min(limit, value))


@dataclass
class ForceLoop:
    """One load axis's loop; :meth:`command` once per control cycle of ``dt`` seconds."""

    volts_per_newton: float  # OF volts per newton at the nut (the stand's scale)
    dt: float  # s, the control cycle
    integral_gain: float = 4.0  # 1/s on the force error, in command volts
    integral_limit: float = 2.0  # V the integral may add or take
    slew: float = 500.0  # N/s the setpoint moves at
    output_limit: float = 9.99  # V, the DMC-4030's torque command range
    setpoint: float = 0.0  # N, where the slewed setpoint is now
    integral: float = 0.0  # V

    def reset(self) -> None:
        """A new coupling engages at zero force."""
        self.setpoint = self.integral = 0.0

    def command(self, target: float, measured: float) -> float:
        """The OF volts for this cycle, toward ``target`` N with ``measured`` N on the cell."""
        self.setpoint += _clamp(target - self.setpoint, self.slew * self.dt)
        error = self.setpoint - measured
        self.integral = _clamp(self.integral
                               + self.integral_gain * error * self.volts_per_newton * self.dt,
                               self.integral_limit)
        if not self.setpoint and not measured:
            return 0.0  # nothing asked and nothing felt: no torque at all
        return _clamp(self.setpoint * self.volts_per_newton + self.integral, self.output_limit)
