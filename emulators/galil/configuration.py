"""Set-up commands real clients send before they move anything.

Commutation (BA, BM, BZ), gearing (GA, GR), find index (FI), vector rates (VS, VA, VD), output bits
(OB), the user record variables (ZA), the IP address (IA), listings (LV, LA, LL) and NO.

Each handler has the command table's signature and is registered in :data:`HANDLERS`, which
:mod:`emulators.galil.commands` merges into its own; this module imports nothing of that
table, so it reads on its own.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from typing import TYPE_CHECKING

from . import numfmt
from .arguments import fields
from .errors import CommandRejected
from .expression import evaluate
from .model import AXES, Port
from .operands import Operands
from .registry import registrar

if TYPE_CHECKING:
    from .controller import Controller

Handler = Callable[["Controller", str, Port], "str | None"]
HANDLERS: dict[str, Handler] = {}

#: Vector plane rates at power-up (S and T planes): VS counts/s, VA and VD counts/s².
VECTOR_DEFAULTS = {"VS": 25000.0, "VA": 256000.0, "VD": 256000.0}
#: TC 161, "Sine amp axis not initialized": BZ on an axis BA did not make brushless.
_NOT_BRUSHLESS = 161
_BZ_TIMING = re.compile(r"^\s*<\s*([^>]+?)\s*(?:>\s*(.+?)\s*)?$")


command = registrar(HANDLERS)


def _value(ctl: Controller, text: str) -> float:
    return evaluate(text, Operands(ctl))


@command("NO")
def no_operation(ctl: Controller, rest: str, port: Port) -> None:
    """NO (and ``'``): a comment; the rest of the instruction is not read."""


@command("OB")
def output_bit(ctl: Controller, rest: str, port: Port) -> None:
    """OB n,expr: output n on when expr is non-zero, off when zero."""
    parts = [p.strip() for p in rest.split(",")]
    if len(parts) != 2 or not all(parts):
        raise CommandRejected(50)
    n = int(_value(ctl, parts[0]))
    if not 1 <= n <= 8:
        raise CommandRejected(6)
    bit = 1 << (n - 1)
    ctl.outputs = ctl.outputs | bit if _value(ctl, parts[1]) else ctl.outputs & ~bit
    ctl.plant.set_outputs(ctl.outputs)


@command("ZA")
def user_record_variable(ctl: Controller, rest: str, port: Port) -> str | None:
    """ZA: the user variable each axis carries in the data record (integer)."""
    out = []
    for k, text in fields(rest):
        if text == "?":
            out.append(numfmt.integer(ctl.za[k]))
            continue
        value = _value(ctl, text)
        if not -2147483648 <= value <= 2147483647:
            raise CommandRejected(6)
        ctl.za[k] = int(value)
    return ",".join(out) if out else None


def _vector(name: str) -> Handler:
    def handler(ctl: Controller, rest: str, port: Port) -> str | None:
        arg = rest.strip()
        m = re.fullmatch(r"([ST])\s*=\s*(.+)", arg)
        pairs = [("ST".index(m.group(1)), m.group(2))] if m else [
            (i, p.strip()) for i, p in enumerate(arg.split(",")) if p.strip()]
        out = []
        for plane, text in pairs:
            if plane > 1:
                raise CommandRejected(4)
            if text == "?":
                out.append(numfmt.integer(ctl.vector[name][plane]))
                continue
            value = _value(ctl, text)
            top = 22_000_000 if name == "VS" else 1_073_740_800
            if not 2 <= value <= top:
                raise CommandRejected(6)
            step = 2 if name == "VS" else 1024
            ctl.vector[name][plane] = max(step, int(value // step) * step)
        return ",".join(out) if out else None

    return handler


for _name in VECTOR_DEFAULTS:
    HANDLERS[_name] = _vector(_name)


# -- commutation ---------------------------------------------------------------------------


@command("BA")
def brushless_axis(ctl: Controller, rest: str, port: Port) -> None:
    """BA: the named axes are driven by sine commutation.

    A brushless motor on the controller's own commutation; each must then be zeroed with BZ before
    SH.
    """
    axes = ctl.axis_letters(rest)
    if not rest.strip():
        raise CommandRejected(50)
    for a in axes:
        if not a.motor_off:
            raise CommandRejected(135)
    for a in axes:
        a.brushless = True
        a.commutated = False


@command("BZ")
def brushless_zero(ctl: Controller, rest: str, port: Port) -> str | None:
    """BZ: drive each named brushless axis to its magnetic zero.

    With the given voltage, then leave it servoing there (``BZ <t >u`` sets the hold time and the
    voltage).
    """
    timing = _BZ_TIMING.match(rest)
    if timing:
        ctl.bz_time = int(_value(ctl, timing.group(1)))
        if timing.group(2):
            ctl.bz_volts = _value(ctl, timing.group(2))
        return None
    out = []
    for k, text in fields(rest):
        a = ctl.axes[k]
        if text == "?":
            out.append(numfmt.volts(a.bz))
            continue
        volts = _value(ctl, text)
        if not -9.998 <= volts <= 9.998:
            raise CommandRejected(6)
        if not a.brushless:
            raise CommandRejected(_NOT_BRUSHLESS)
        if not a.bm:
            raise CommandRejected(_NOT_BRUSHLESS)
        a.bz = volts
        a.commutated = True
        a.servo_here()
    return ",".join(out) if out else None


# -- gearing and find index -------------------------------------------------------------------


@command("GA")
def gear_master(ctl: Controller, rest: str, port: Port) -> str | None:
    """GA: each axis's gearing master.

    ``A``–``C`` its encoder, ``CA``–``CC`` its commanded position, ``N`` none. GR then sets the
    ratio and the follower moves with its master.
    """
    out = []
    for k, text in fields(rest):
        a = ctl.axes[k]
        if text == "?":
            out.append(numfmt.integer(a.ga if a.ga >= 0 else -1))
            continue
        spec = text.replace(" ", "").upper()
        if spec == "N":
            a.ga = -1
            continue
        commanded = spec.startswith("C") and len(spec) == 2
        letter = spec[-1]
        if len(spec) not in (1, 2) or letter not in AXES or (len(spec) == 2 and not commanded):
            raise CommandRejected(6)
        master = ctl.axes[AXES.index(letter)]
        if master is a:
            raise CommandRejected(6)
        a.ga_commanded = commanded
        a.gear_prev = master.rp if commanded else float(master.tp)
        a.ga = master.index
    return ",".join(out) if out else None


@command("FI")
def find_index(ctl: Controller, rest: str, port: Port) -> None:
    """FI: the next BG finds the encoder's index pulse.

    It creeps at HV (in the direction of JG's sign) to the index and defines that position as 0
    (stop code 10).
    """
    axes = ctl.axis_letters(rest)
    if any(a.profiling for a in axes):
        raise CommandRejected(7)
    for a in axes:
        a.next_mode = "FI"


# -- network and listings -------------------------------------------------------------------


@command("IA")
def ip_address(ctl: Controller, rest: str, port: Port) -> str | None:
    """IA: the controller's IP address; ``IA ?`` reads it as four comma-separated bytes.

    Setting it is accepted and kept; the emulator stays on the server's socket.
    """
    arg = rest.strip()
    if arg == "?":
        return ", ".join(numfmt.integer(b).strip() for b in ctl.ip_address)
    parts = [p.strip() for p in arg.split(",")]
    if len(parts) == 4:
        values = [int(_value(ctl, p)) for p in parts]
        if not all(0 <= v <= 255 for v in values):
            raise CommandRejected(128)
        ctl.ip_address = values
        return None
    if len(parts) == 1 and parts[0]:
        word = int(_value(ctl, parts[0])) & 0xFFFFFFFF
        ctl.ip_address = [(word >> s) & 0xFF for s in (24, 16, 8, 0)]
        return None
    raise CommandRejected(128)


@command("LV")
def list_variables(ctl: Controller, rest: str, port: Port) -> str:
    """``LV``: the variables and their values."""
    return "\r\n".join(f"{name}= {ctl.format_variable(v).strip()}"
                       for name, v in sorted(ctl.variables.items()))


@command("LA")
def list_arrays(ctl: Controller, rest: str, port: Port) -> str:
    """``LA``: the arrays and their sizes."""
    return "\r\n".join(f"{name}[{len(a)}]" for name, a in sorted(ctl.arrays.items()))


@command("LL")
def list_labels(ctl: Controller, rest: str, port: Port) -> str:
    """``LL``: the program's labels and their lines."""
    return "\r\n".join(f"#{label}={line}" for label, line in ctl.threads.labels().items())


