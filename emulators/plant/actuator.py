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
"""

from __future__ import annotations

import math

from .parameters import ActuatorParameters

TWO_PI = 2.0 * math.pi
#: Below this speed Coulomb friction fades linearly (keeps the explicit step from chattering).
STICTION_SPEED = 2.0  # rad/s
#: The thermal nodes are integrated every this many mechanical steps, from the energy the
#: steps deposited: their time constants are tens of seconds, the servo's step a millisecond.
THERMAL_EVERY = 8


class Actuator:
    """State and physics of one actuator; positions in metres from mid-stroke."""

    def __init__(self, p: ActuatorParameters, ambient: float, bus_voltage: float) -> None:
        self.p = p
        self.bus = bus_voltage
        self.ambient = ambient
        self.metres_per_rad = p.lead / TWO_PI
        self.counts_per_rad = p.counts_per_rev / TWO_PI
        self.angle = 0.0  # rad
        self.speed = 0.0  # rad/s
        self.current = 0.0  # A, measured by the current sensor (amplifier output)
        self.torque = 0.0  # N·m, made by the motor
        self.t_winding = ambient
        self.t_housing = ambient
        self.t_nut = ambient
        self.insulation_used = 0.0  # fraction of insulation life used (1 = short)
        self.motor_failed = False  # current diverted to a sink: no torque
        self.winding_shorted = False
        self.jam_force = 0.0  # N of friction at the nut (set by the stand from its faults)
        self.friction_power = 0.0
        self.jam_power = 0.0
        self._copper_j = 0.0  # energy deposited since the last thermal step, J
        self._friction_j = 0.0
        self._jam_j = 0.0
        self._heat_dt = 0.0
        self._heat_n = 0
        self.r_hot = self._resistance()

    def _resistance(self) -> float:
        """Winding resistance at its present temperature (changes only with a thermal step)."""
        p = self.p
        return p.resistance * (1.0 + p.resistance_tempco * (self.t_winding - 25.0))

    @property
    def position(self) -> float:
        """Nut position, m from mid-stroke (positive = extended)."""
        return self.angle * self.metres_per_rad

    @property
    def velocity(self) -> float:
        return self.speed * self.metres_per_rad

    def encoder(self) -> int:
        return math.floor(self.angle * self.counts_per_rad + 0.5)

    def step(self, volts: float, force: float, dt: float) -> None:
        """Advance the mechanics by ``dt`` with ``force`` (N, compressive +) at the nut."""
        p = self.p
        w = self.speed
        r_hot = self.r_hot
        i = p.amplifier_gain * volts
        limit = p.current_limit
        if i * w > 0:  # motoring: the bus must cover the back-EMF
            limit = min(limit, max(0.0, (self.bus - p.torque_constant * abs(w)) / r_hot))
        if i > limit:
            i = limit
        elif i < -limit:
            i = -limit
        self.current = i
        tau_m = 0.0 if self.motor_failed else p.torque_constant * i
        self.torque = tau_m
        # External force through the screw: the motor needs F·lead/(2π η) to drive a load,
        # and sees only F·lead·η/(2π) when the load drives it.
        tau_f = force * self.metres_per_rad
        tau_f = tau_f / p.efficiency if tau_f * w >= 0 else tau_f * p.efficiency
        fade = w / STICTION_SPEED if abs(w) < STICTION_SPEED else math.copysign(1.0, w)
        tau_c = (p.coulomb + self.jam_force * self.metres_per_rad) * fade
        # Viscous friction implicit: stable at any sample time.
        w = (w + dt * (tau_m - tau_f - tau_c) / p.inertia) / (1.0 + dt * p.viscous / p.inertia)
        self.speed = w
        self.angle += w * dt
        friction = abs(p.coulomb * fade * w) + p.viscous * w * w
        jam = abs(self.jam_force * self.metres_per_rad * fade * w)
        self.friction_power = friction
        self.jam_power = jam
        if not self.motor_failed:
            self._copper_j += i * i * r_hot * dt
        self._friction_j += friction * dt
        self._jam_j += jam * dt
        self._heat_dt += dt
        self._heat_n += 1
        if self._heat_n >= THERMAL_EVERY:
            self._heat()

    def _heat(self) -> None:
        p = self.p
        dt = self._heat_dt
        copper = self._copper_j / dt
        friction = self._friction_j / dt
        jam = self._jam_j / dt
        self._copper_j = self._friction_j = self._jam_j = self._heat_dt = 0.0
        self._heat_n = 0
        to_housing = (self.t_winding - self.t_housing) / p.winding_to_housing
        self.t_winding += dt * (copper - to_housing) / p.winding_capacity
        to_ambient = (self.t_housing - self.ambient) / p.housing_to_ambient
        self.t_housing += dt * (to_housing + friction - to_ambient) / p.housing_capacity
        self.t_nut += dt * (jam - (self.t_nut - self.ambient) / p.nut_to_ambient) / p.nut_capacity
        self.r_hot = self._resistance()
        over = self.t_winding - p.insulation_temperature
        if over > 0 and not self.winding_shorted:
            self.insulation_used += dt / p.insulation_time * 2.0 ** (over / p.insulation_doubling)
            if self.insulation_used >= 1.0:
                self.winding_shorted = True
                self.motor_failed = True
