"""Operands (``_TPA``, ``_TC``, ``_BV``…), I/O functions and variables for expressions.

This is the expression :class:`~emulators.galil.expression.Context` of a live controller:
every ``MG _xx`` a client polls reads the same axis state the data record is built from.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .errors import CommandRejected

if TYPE_CHECKING:
    from .controller import Controller

#: Per-axis operands that read an Axis attribute directly.
_AXIS_ATTRS = {
    "TP": "reported_tp", "TE": "te", "TD": "td", "TV": "tv", "TT": "tt", "SC": "stop_code",
    "SP": "sp", "AC": "ac", "DC": "dc", "ER": "er", "OE": "oe", "TL": "tl", "TK": "tk",
    "KP": "kp", "KI": "ki", "KD": "kd", "MT": "mt", "LD": "ld", "FL": "fl", "BL": "bl",
    "SD": "sd", "HV": "hv", "IT": "it", "PA": "pa", "PR": "pr", "PT": "pt", "IL": "il",
    "OF": "of", "AG": "ag", "AU": "au", "BR": "br", "CE": "ce", "BM": "bm", "GR": "gr",
    "BZ": "bz",
}


class Operands:
    """The values expressions read on a controller: operands, functions, variables, arrays."""
    def __init__(self, ctl: Controller) -> None:
        self.ctl = ctl

    def operand(self, name: str) -> float:
        """An operand's value (``_TPA``, ``_BGA``, ``_TC``…)."""
        ctl = self.ctl
        key, suffix = name[1:3], name[3:]
        if suffix and suffix[0] in "ABCDEFGH" and (key in _AXIS_ATTRS or key in _AXIS_DERIVED):
            letter = suffix[0]
            if letter not in "ABC" or len(suffix) > 1:
                raise CommandRejected(1)
            axis = ctl.axes["ABC".index(letter)]
            if key in _AXIS_ATTRS:
                return float(getattr(axis, _AXIS_ATTRS[key]))
            if key == "ZA":
                return float(ctl.za[axis.index])
            return float(_AXIS_DERIVED[key](axis))
        getter = _GLOBAL.get(key)
        if getter is None:
            raise CommandRejected(1)
        return float(getter(ctl, suffix))

    def function(self, name: str, arg: float) -> float:
        """A function's value (``@AN[2]``, ``@IN[1]``…)."""
        ctl = self.ctl
        n = int(arg)
        if name == "AN":
            if not 1 <= n <= 8:
                raise CommandRejected(56)
            return round(ctl.plant.analog_input(n) * 3276.8) / 3276.8
        if name == "IN":
            if not 1 <= n <= 8:
                raise CommandRejected(56)
            return float((ctl.plant.digital_inputs() >> (n - 1)) & 1)
        if name == "OUT":
            if not 1 <= n <= 8:
                raise CommandRejected(56)
            return float((ctl.outputs >> (n - 1)) & 1)
        raise CommandRejected(57)

    def variable(self, name: str) -> float:
        """A variable's value."""
        try:
            return self.ctl.variables[name]
        except KeyError:
            if name in self.ctl.arrays:
                raise CommandRejected(55) from None
            raise CommandRejected(1) from None

    def array_element(self, name: str, index: float) -> float:
        """An array element's value."""
        array = self.ctl.arrays.get(name)
        if array is None:  # reading an array never dimensioned: "Bad function or array"
            raise CommandRejected(57)
        i = int(index)
        if i == -1:
            return float(len(array))
        if not 0 <= i < len(array):
            raise CommandRejected(56)
        return array[i]

    def time(self) -> float:
        """``TIME``: the servo sample counter."""
        return float(self.ctl.sample)


_AXIS_DERIVED = {
    "RP": lambda a: round(a.rp),
    "BG": lambda a: int(a.profiling),
    "MO": lambda a: int(a.motor_off),
    "TS": lambda a: a.switches(),
    "JG": lambda a: abs(a.jg),
    "LF": lambda a: int(not a.forward_active),
    "LR": lambda a: int(not a.reverse_active),
    "HM": lambda a: int(a.home_active),
    "DP": lambda a: a.tp,
    "DE": lambda a: a.td,
    "ZA": lambda a: 0,  # read from the controller's ZA list (operand() above)
    "GA": lambda a: a.ga,
    "BA": lambda a: int(a.brushless),
}


def _handle_status(ctl: Controller, suffix: str) -> float:
    if len(suffix) != 2 or suffix[0] not in "ABCDEFGH":
        raise CommandRejected(1)
    port = ctl.handles.get("ABCDEFGH".index(suffix[0]))
    field = int(suffix[1])
    if field == 2:
        return 0 if port is None else (-2 if port.kind == "tcp" else -1)
    if port is None:
        return 0
    if field == 0:
        a, b, c, d = (int(x) for x in port.peer[0].split("."))
        return float((a << 24 | b << 16 | c << 8 | d) - (1 << 32 if a >= 128 else 0))
    if field == 1:
        return float(port.peer[1])
    return 0.0


_GLOBAL = {
    "TM": lambda c, s: c.tm,
    "BV": lambda c, s: 3,
    "BN": lambda c, s: c.serial_number,
    "TC": lambda c, s: c.tc,
    "TI": lambda c, s: c.plant.digital_inputs() & 0xFF if s in ("", "0") else 0,
    "OP": lambda c, s: c.outputs if s in ("", "0") else 0,
    "CO": lambda c, s: 0,
    "AQ": lambda c, s: c.aq[int(s) - 1] if s.isdigit() and 1 <= int(s) <= 8 else 0,
    "CF": lambda c, s: ord(c.cf),
    "CW": lambda c, s: c.cw,
    "DR": lambda c, s: c.dr_samples if s in ("", "0") else (
        -1 if c.dr_handle is None else c.dr_handle
    ),
    "NO": lambda c, s: c.threads.mask(),
    "XQ": lambda c, s: c.threads.line(int(s or 0)),
    "LZ": lambda c, s: int(c.lz),
    "IH": _handle_status,
    "IA": lambda c, s: {"2": 8 - len(c.handles)}.get(s, 0),
    "CN": lambda c, s: c.cn[int(s or 0)] if (s or "0").isdigit() and int(s or 0) < 5 else 0,
    "HX": lambda c, s: 1.0 if (s or "0").isdigit() and int(s or "0") in c.threads.threads else 0.0,
    "AB": lambda c, s: 1.0,  # the abort input is not wired: inactive (high)
    "VS": lambda c, s: c.vector["VS"][1 if s == "T" else 0],
    "VA": lambda c, s: c.vector["VA"][1 if s == "T" else 0],
    "VD": lambda c, s: c.vector["VD"][1 if s == "T" else 0],
    "UL": lambda c, s: 510 - len(c.variables),
    "DA": lambda c, s: 30 - len(c.arrays),
    "DM": lambda c, s: 24000 - sum(len(a) for a in c.arrays.values()),
}
