"""The paper's supply rule on the controller: 6 A at 28 V (Sec. VIII).

To the load and test actuators together, shared by the DMC-4030's continuous torque limits (TL).

Why on the controller and not only in the supervisor: the supervisor sees the motor
currents a control cycle late and can only stop the run; TL clamps every servo sample, so a
jammed or failed motor draws its share and no more, and the run goes on to the failure it
is for. Only one test actuator is driven at a time (the coupled one), so each test axis gets
the test share; the load axis gets the rest.
"""

from __future__ import annotations

from hil.scenario.stand import GalilSettings

#: The controller's largest torque command, V (DMC-40x0 TL range 0–9.9982).
TL_MAX = 9.9982


def torque_limits(galil: GalilSettings, axes: str = "ABC") -> str:
    """``TL`` of the nominal, faulty and load axes from a stand file's ``[galil]``.

    ``axes`` in that order; ``torque_limit`` in amps over ``amplifier_amps_per_volt``; without
    ``torque_limit`` every axis gets the controller's full range.
    """
    limit = galil.torque_limit
    if limit is None:
        return ";".join(f"TL{a}={TL_MAX:.4f}" for a in axes)
    per_amp = 1.0 / galil.amplifier_amps_per_volt
    test = min(limit.test * per_amp, TL_MAX)
    load = min(limit.load * per_amp, TL_MAX)
    return f"TL{axes[0]}={test:.4f};TL{axes[1]}={test:.4f};TL{axes[2]}={load:.4f}"
