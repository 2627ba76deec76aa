"""One ball-screw actuator: the paper's Model 1 electromechanics and eq. 5 thermal dynamics.

Mechanics (per servo sample): the amplifier turns the Galil command volts into current
(current mode, limited by the amplifier and by the back-EMF headroom of the 28 V bus); the
motor torque ``K_t·i`` drives the rotor and screw against viscous and Coulomb friction, the
external force at the nut (through the screw lead and its efficiency, which depends on
whether the motor drives the load or the load back-drives the motor) and any jam friction:
``J dω/dt = K_t i − B ω − τ_c − τ_L``, i.e. ``i = (J dω/dt + B ω + τ_L)/K_t``.

Thermal (two nodes so the housing thermocouple lags the winding, plus the nut):
``C_w dT_w/dt = R(T_w) i² − (T_w − T_h)/R_wh``,
``C_h dT_h/dt = (T_w − T_h)/R_wh + P_friction − (T_h − T_a)/R_ha``,
``C_n dT_n/dt = P_jam − (T_n − T_a)/R_na``.
Above the insulation temperature the winding insulation ages (the rate doubles every few
kelvin); when its life is used up the winding shorts and the motor fails.

The equations are compiled in :mod:`.physics` (they run 1024 times a stand second); an
:class:`Actuator` is the readable view of one actuator's record there.
"""

from __future__ import annotations

import numpy as np

from ..record_view import record_field
from . import physics
from .parameters import ActuatorParameters
from .physics import TWO_PI

_PARAMETERS = ("lead", "efficiency", "inertia", "viscous", "coulomb", "torque_constant",
               "resistance", "resistance_tempco", "amplifier_gain", "current_limit",
               "winding_capacity", "housing_capacity", "winding_to_housing",
               "housing_to_ambient", "nut_capacity", "nut_to_ambient",
               "insulation_temperature", "insulation_time", "insulation_doubling")
_STATE = ("angle", "speed", "current", "torque", "t_winding", "t_housing", "t_nut",
          "insulation_used", "jam_force", "friction_power", "jam_power", "r_hot",
          "motor_failed", "winding_shorted", "bus", "ambient", "metres_per_rad",
          "counts_per_rad")


def initial_state(record: np.void, p: ActuatorParameters, ambient: float,
                  bus_voltage: float) -> None:
    """Fill one actuator's record: its parameters, at rest at mid-stroke and ambient."""
    for name in _PARAMETERS:
        record[name] = getattr(p, name)
    record["half_stroke"] = p.stroke / 2
    record["bus"] = bus_voltage
    record["ambient"] = ambient
    record["metres_per_rad"] = p.lead / TWO_PI
    record["counts_per_rad"] = p.counts_per_rev / TWO_PI
    for name in ("t_winding", "t_housing", "t_nut"):
        record[name] = ambient
    record["r_hot"] = physics.resistance(record)


class Actuator:
    """State of one actuator (positions in metres from mid-stroke), read from its record."""

    def __init__(self, p: ActuatorParameters, state: np.void) -> None:
        self.p = p
        self._state = state

    @property
    def position(self) -> float:
        """Nut position, m from mid-stroke (positive = extended)."""
        return self.angle * self.metres_per_rad

    @property
    def velocity(self) -> float:
        """Nut velocity in m/s."""
        return self.speed * self.metres_per_rad

    def encoder(self) -> int:
        """Encoder counts."""
        return physics.encoder(self._state)


for _name in _STATE:
    setattr(Actuator, _name, record_field(_name, "the actuator's record"))
