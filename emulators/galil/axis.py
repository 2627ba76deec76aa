"""One DMC-4030 axis as the command layer sees it: a view of its record in the servo state.

The servo's state lives in a structured array that the compiled servo (:mod:`.servo`) steps;
this view gives the commands and operands their attribute names on it (``axis.kp = 6``,
``axis.tp``), keeps each parameter's value exactly as the command set it (an int stays an
int for its query), and starts, stops and aborts profiles through the servo's own functions.
"""

from __future__ import annotations

import numpy as np

from ..record_view import record_field
from . import servo
from .servo import (  # noqa: F401 - the stop codes are part of the axis's vocabulary
    MODES,
    SC_ABORT,
    SC_DONE,
    SC_FORWARD_LIMIT,
    SC_HOMED,
    SC_OFF_ON_ERROR,
    SC_REVERSE_LIMIT,
    SC_RUNNING,
    SC_STOP,
)

_MIRRORED = tuple(name for name, _ in servo.PARAMETER_FIELDS)
_STATE = tuple(name for name, _ in servo.STATE_FIELDS if name != "mode")


class Axis:
    """One axis: ``state`` is its record in the servo's array, ``history`` its TV window."""

    def __init__(self, index: int, parameters: dict[str, float], state: np.void,
                 history: np.ndarray) -> None:
        self._state = state
        self._values: dict[str, float] = {}  # each mirrored parameter as the command set it
        self.index = index
        self.letter = "ABCDEFGH"[index]
        self.history = history
        for attr, value in parameters.items():
            setattr(self, attr, value)
        self.jg = 25000.0
        self.gr = 0.0  # GR: no gearing until GA names a master and GR a ratio
        self.ga = -1
        self.ga_commanded = False
        #: PA was set since the last move ended (else PA? reads where a stop left it)
        self.pa_fresh = False
        self.brushless = False  # BA: sine commutation by the controller
        self.commutated = False  # BZ has found the magnetic zero
        self.bz = 0.0
        self.pa = 0
        self.pr = 0
        self.next_mode = "PR"

    @property
    def mode(self) -> str:
        """The profiler's mode: "", "PA", "PR", "JG" or "HM"."""
        return MODES[self._state["mode"]]

    @mode.setter
    def mode(self, name: str) -> None:
        self._state["mode"] = MODES.index(name)

    # -- commands ---------------------------------------------------------------------

    def servo_here(self) -> None:
        """``SH``: hold where the axis is, with the servo on."""
        self.ref = self.rp = float(self.tp)
        self.vel = 0.0
        self.integral = 0.0
        self.e_prev = 0
        self.te = 0
        self.motor_off = False
        self.error_exceeded = False

    def turn_off(self) -> None:
        """``MO``: the motor off."""
        servo.turn_off(self._state)

    def begin(self, mode: str) -> None:
        """Start a profile; the controller has already checked the BG rules."""
        self.mode = "HM" if mode == "FI" else mode
        self.pa_fresh = False
        self.profiling = True
        self.stopping = False
        self.profile_done = False
        self.final_decel = False
        self.stop_code = SC_RUNNING
        if mode == "PA":
            self.target = float(self.pa)
        elif mode == "PR":
            self.target = self.ref + self.pr
        elif mode == "HM":
            self.hm_phase = 1
        elif mode == "FI":  # the index search alone, at HV, the way JG's sign points
            self.hm_phase = 4
            self.hm_dir = -1 if self.jg < 0 else 1
            self.index_prev = self.tp - self.offset

    def stop(self, code: int = SC_STOP, decel: float | None = None) -> None:
        """Decelerated stop (ST, limit switches); at DC unless told otherwise."""
        servo.stop(self._state, code, self.dc if decel is None else decel)

    def abort(self) -> None:
        """``AB``: end the axis's profile at once."""
        servo.abort(self._state)

    def direction(self) -> int:
        """Which way the axis is (or is about to be) travelling: +1, −1 or 0."""
        return servo.direction(self._state)

    def pending_direction(self, mode: str) -> int:
        """The direction the next BG would move in (−1, 0, +1), for the limit-switch check."""
        if mode == "JG":
            return (self.jg > 0) - (self.jg < 0)
        if mode == "PA":
            d = self.pa - self.ref
        elif mode == "PR":
            d = self.pr
        else:
            return 0
        return (d > 0) - (d < 0)

    # -- reporting ------------------------------------------------------------------------

    @property
    def reported_tp(self) -> int:
        """TP as the host reads it (commands, operands, data record)."""
        return self.tp + self.sensor_error

    def switches(self) -> int:
        """The TS / record switch byte (limit bits 1 while the switch is inactive)."""
        return servo.switches(self._state)

    def record_switches(self) -> int:
        """The record's switch byte of this axis."""
        return servo.record_switches(self._state)

    def status_word(self) -> int:
        """The record's status word of this axis."""
        return servo.status_word(self._state)


def _mirrored_field(name: str) -> property:
    def get(self: Axis):
        return self._values[name]

    def put(self: Axis, value) -> None:
        self._values[name] = value
        self._state[name] = value

    return property(get, put, doc=f"``{name}``, as the command set it and as the servo reads it")


for _name in _STATE:
    setattr(Axis, _name, record_field(_name, "the servo state"))
for _name in _MIRRORED:
    setattr(Axis, _name, _mirrored_field(_name))
