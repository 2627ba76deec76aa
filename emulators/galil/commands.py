r"""The DMC-4030 command table: one handler per two-letter mnemonic.

A handler takes the controller, the text after the mnemonic and the port, and returns the
reply data (``str``; the frame ``\r\n:`` is added by the caller), raw ``bytes`` (``QR``) or
``None`` for a bare ``:``; it raises :class:`CommandRejected` with the TC code for ``?``.
Per-axis parameters (KP, SP, AC, …) are not handlers but rows of ``parameters.toml``.
"""

from __future__ import annotations

import math
import re
import time
from collections.abc import Callable
from typing import TYPE_CHECKING

from drivers.galil.protocol import TC_MESSAGES

from . import configuration, numfmt
from .arguments import fields
from .axis import SC_RUNNING, SC_STOP, Axis
from .errors import CommandRejected
from .expression import evaluate
from .message import render
from .model import COMMAND_SET, FIRMWARE, MODEL, N_AXES, NO_REPLY, PARAMETERS, Port
from .operands import Operands
from .registry import registrar

if TYPE_CHECKING:
    from .controller import Controller

Handler = Callable[["Controller", str, Port], "str | bytes | None"]
HANDLERS: dict[str, Handler] = {}

_VARIABLE = re.compile(r"^([A-Za-z][A-Za-z0-9]{0,7})\s*(?:\[(.+)\])?\s*=\s*(.*)$")
_MNEMONIC = re.compile(r"[A-Z][A-Z]")
_DM = re.compile(r"^([A-Za-z][A-Za-z0-9]{0,7})\s*\[\s*(\d+)\s*\]$")


command = registrar(HANDLERS)


def execute(ctl: Controller, text: str, port: Port) -> str | bytes | None:
    """Run one instruction (no ``;``) and return its reply data.

    Two capital letters make a command, never a variable: a mnemonic the table does not
    carry out is refused (``AUA=9`` must not quietly become a variable that a later
    ``AUA=?`` reads back). Anything else of the form ``name=expr`` is a variable.
    """
    if text[0] in "_#":
        raise CommandRejected(1)
    mnemonic, rest = text[:2], text[2:]
    if _MNEMONIC.match(mnemonic):
        handler = HANDLERS.get(mnemonic)
        if handler is not None:
            return handler(ctl, rest, port)
        if mnemonic in PARAMETERS:
            return axis_parameter(ctl, mnemonic, rest)
        raise CommandRejected(2 if COMMAND_SET.get(mnemonic, {}).get("status") == "program"
                              else 1)
    m = _VARIABLE.match(text)
    if m:
        return assign(ctl, m.group(1), m.group(2), m.group(3))
    raise CommandRejected(1)


# -- argument forms -------------------------------------------------------------------------


def axis_parameter(ctl: Controller, name: str, rest: str) -> str | None:
    """An axis parameter command (``KP``, ``AC``, …): its query or its assignment per axis."""
    spec = PARAMETERS[name]
    pairs = fields(rest)
    if not pairs:
        if rest.strip() and re.fullmatch(r"\s*[A-H]+\s*", rest):
            raise CommandRejected(50)
        return None
    queries = []
    for k, text in pairs:
        axis = ctl.axes[k]
        if text == "?":
            queries.append(format_parameter(ctl, spec, getattr(axis, spec["attr"])))
            continue
        value = evaluate(text, operands(ctl))
        set_parameter(ctl, axis, name, spec, value)
    return ",".join(queries) if queries else None


def format_parameter(ctl: Controller, spec: dict, value: float) -> str:
    """A parameter's value as the controller prints it (gain, volts, integer or decimal)."""
    kind = spec["format"]
    if kind == "gain":
        return numfmt.gain(value)
    if kind == "volts":
        return numfmt.volts(value)
    if kind == "fixed4":
        return numfmt.decimal(value, 10, 4)
    if kind == "position":
        return ctl.format_position(value)
    if kind == "mt":
        return numfmt.decimal(value, 1, 1) if value % 1 else numfmt.integer(value)
    return numfmt.integer(value)


def set_parameter(ctl: Controller, axis: Axis, name: str, spec: dict, value: float) -> None:
    """Set one axis's parameter, with the controller's checks (motor off, moving)."""
    if spec.get("needs_motor_off") and not axis.motor_off:
        raise CommandRejected(135)
    if spec.get("moving_pa") is False and axis.profiling and axis.mode in ("PA", "PR"):
        raise CommandRejected(7)
    if spec.get("absolute"):
        value = abs(value)
    if "choices" in spec:
        if value not in spec["choices"]:
            raise CommandRejected(6)
    else:
        if not spec["min"] <= value <= spec["max"]:
            raise CommandRejected(6)
        step = spec["resolution"] * (1000.0 / ctl.tm) ** spec.get("tm_scaled", 0)
        if spec.get("rounding") == "down":
            value = max(math.floor(value / step) * step, step if value else 0.0)
        else:
            value = round(value / step) * step
    if spec["format"] in ("int", "position") and float(value).is_integer():
        value = int(value)
    setattr(axis, spec["attr"], value)
    if name == "PT":
        start_tracking(axis) if value == 1 else axis.stop(SC_STOP)


def start_tracking(axis: Axis) -> None:
    """PT1: from now on PA moves the axis without BG."""
    axis.pt = 1
    axis.mode = "PA"
    axis.target = axis.ref
    axis.pa = round(axis.ref)
    axis.profiling = True
    axis.profile_done = False
    axis.stopping = False
    axis.stop_code = SC_RUNNING


def operands(ctl: Controller) -> Operands:
    """The operand and function view of the controller that expressions read."""
    return Operands(ctl)


def assign(ctl: Controller, name: str, index: str | None, value: str) -> str | None:
    """``name=value`` or ``name[index]=value``: a variable or an array element."""
    ctx = operands(ctl)
    if index is not None:
        array = ctl.arrays.get(name)
        if array is None:
            raise CommandRejected(82)
        i = int(evaluate(index, ctx))
        if not 0 <= i < len(array):
            raise CommandRejected(56)
        if value.strip() == "?":
            return ctl.format_variable(array[i])
        array[i] = evaluate(value, ctx)
        return None
    if value.strip() == "?":
        if name not in ctl.variables:
            raise CommandRejected(1)
        return ctl.format_variable(ctl.variables[name])
    if name not in ctl.variables and len(ctl.variables) >= 510:
        raise CommandRejected(67)
    ctl.variables[name] = evaluate(value, ctx)
    return None


# -- motion -----------------------------------------------------------------------------------


def _not_moving(axes: list[Axis]) -> None:
    if any(a.profiling for a in axes):
        raise CommandRejected(7)


@command("SH")
def servo_here(ctl: Controller, rest: str, port: Port) -> None:
    """``SH``: servo here on the named axes."""
    axes = ctl.axis_letters(rest)
    _not_moving(axes)
    for a in axes:
        a.servo_here()


@command("MO")
def motor_off(ctl: Controller, rest: str, port: Port) -> None:
    """``MO``: motor off on the named axes."""
    axes = ctl.axis_letters(rest)
    _not_moving(axes)
    for a in axes:
        a.turn_off()


@command("BG")
def begin(ctl: Controller, rest: str, port: Port) -> None:
    """``BG``: begin the named axes' motion, once every one of them may move."""
    axes = ctl.axis_letters(rest)
    for a in axes:  # every axis must pass before any starts
        if a.motor_off:
            raise CommandRejected(20)
        if a.profiling:
            raise CommandRejected(21)
        d = a.pending_direction(a.next_mode)
        target = a.pa if a.next_mode == "PA" else a.ref + a.pr
        if (d > 0 and (a.forward_active or (a.next_mode != "JG" and target > a.fl))) or (
            d < 0 and (a.reverse_active or (a.next_mode != "JG" and target < a.bl))
        ):
            raise CommandRejected(22)
    for a in axes:
        a.begin(a.next_mode)


@command("ST")
def stop(ctl: Controller, rest: str, port: Port) -> None:
    """``ST``: decelerate the named axes to a stop (with no axes, programs halt too)."""
    axes = ctl.axis_letters(rest)
    if not rest.strip():
        ctl.threads.halt_all()
    for a in axes:
        a.pt = 0
        a.stop(SC_STOP)


@command("AB")
def abort(ctl: Controller, rest: str, port: Port) -> None:
    """``AB``: abort motion and programs (``AB1``: motion only)."""
    arg = rest.strip()
    if arg not in ("", "0", "1"):
        raise CommandRejected(6)
    if arg != "1":
        ctl.threads.halt_all()
    for a in ctl.axes:
        a.pt = 0
        a.abort()


def _position_command(name: str) -> Handler:
    def handler(ctl: Controller, rest: str, port: Port) -> str | None:
        pairs = fields(rest)
        queries = []
        ctx = operands(ctl)
        for k, text in pairs:
            a = ctl.axes[k]
            if text == "?":
                queries.append(_position_query(ctl, name, a))
                continue
            value = evaluate(text, ctx)
            _position_set(ctl, name, a, value)
        return ",".join(queries) if queries else None

    return handler


#: Stop codes of a move that ended before its target: ST, AB, limits, off-on-error.
_STOPPED_SHORT = frozenset({2, 3, 4, 6, 7, 8})


def _position_query(ctl: Controller, name: str, a: Axis) -> str:
    if name == "PA":
        if not a.profiling and not a.pa_fresh and a.stop_code in _STOPPED_SHORT:
            return ctl.format_position(round(a.rp))  # where the stop left the profiler
        return ctl.format_position(a.pa)
    if name == "PR":
        return ctl.format_position(a.pr)
    if name == "JG":
        return numfmt.integer(a.jg)
    if name == "DP":
        return ctl.format_position(a.tp)
    return ctl.format_position(a.td)


def _position_set(ctl: Controller, name: str, a: Axis, value: float) -> None:
    if name == "JG":
        if not -15_000_000 <= value <= 15_000_000:
            raise CommandRejected(6)
        if a.profiling and a.mode != "JG":
            raise CommandRejected(13)
        a.jg = math.trunc(value / 2) * 2.0
        a.sp = abs(a.jg)
        if not a.profiling:
            a.next_mode = "JG"
        return
    if not -2147483648 <= value <= 2147483647:
        raise CommandRejected(6)
    v = round(value)
    if name == "PA":
        if a.profiling and a.pt != 1:
            raise CommandRejected(7)
        a.pa = v
        a.pa_fresh = True
        a.next_mode = "PA"
        if a.pt == 1:
            a.target = float(v)
            # a motor turned off (MO, or off-on-error past ER) does not track: its stop
            # code keeps saying why it stopped until SH turns it back on
            if not a.profiling and not a.motor_off:
                start_tracking(a)
                a.target = float(v)
    elif name == "PR":
        if a.profiling:
            raise CommandRejected(7)
        a.pr = v
        a.next_mode = "PR"
    elif name == "DP":
        if a.profiling:
            raise CommandRejected(7)
        a.offset += v - a.tp
        a.tp = v
        a.ref = a.rp = float(v)
        a.e_prev = 0
        a.integral = 0.0
        a.te = 0
    else:  # DE
        a.aux_offset += v - a.td
        a.td = v


for _name in ("PA", "PR", "JG", "DP", "DE"):
    HANDLERS[_name] = _position_command(_name)
HANDLERS.update(configuration.HANDLERS)


@command("HM")
def home(ctl: Controller, rest: str, port: Port) -> None:
    """``HM``: the next BG homes the named axes."""
    axes = ctl.axis_letters(rest)
    _not_moving(axes)
    for a in axes:
        a.next_mode = "HM"


@command("AM", "MC")
def after_motion(ctl: Controller, rest: str, port: Port) -> None:
    """From the host the command channel waits until the profiles end (TW bounds it)."""
    axes = ctl.axis_letters(rest)
    deadline = time.monotonic() + 32.766
    while any(a.profiling for a in axes):
        if time.monotonic() > deadline:
            raise CommandRejected(8)
        ctl.lock.release()
        try:
            time.sleep(0.001)
        finally:
            ctl.lock.acquire()


# -- tell commands ------------------------------------------------------------------------------

_TELL: dict[str, Callable[[Controller, Axis], str]] = {
    "TP": lambda c, a: c.format_position(a.reported_tp),
    "TE": lambda c, a: c.format_position(a.te),
    "TD": lambda c, a: c.format_position(a.td),
    "RP": lambda c, a: c.format_position(round(a.rp)),
    "TV": lambda c, a: numfmt.integer(a.tv),
    "TT": lambda c, a: numfmt.volts(a.tt),
    "SC": lambda c, a: numfmt.integer(a.stop_code),
    "TS": lambda c, a: numfmt.integer(a.switches()),
}


def _tell(name: str) -> Handler:
    printer = _TELL[name]

    def handler(ctl: Controller, rest: str, port: Port) -> str:
        return ",".join(printer(ctl, a) for a in ctl.axis_letters(rest))

    return handler


for _name in _TELL:
    HANDLERS[_name] = _tell(_name)


# -- errors, status, formats ----------------------------------------------------------------------


@command("TC")
def tell_code(ctl: Controller, rest: str, port: Port) -> str:
    """``TC``: the last error code (``TC1`` with its text); reading it clears it."""
    arg = rest.strip()
    if arg not in ("", "0", "1", "?"):
        raise CommandRejected(6)
    code, ctl.tc = ctl.tc, 0  # reading TC clears it; the operand _TC does not
    if arg == "1":
        return f"{code} {TC_MESSAGES.get(code, '')}".rstrip() if code else "0"
    return numfmt.integer(code)


@command("TB")
def tell_status_byte(ctl: Controller, rest: str, port: Port) -> str:
    """``TB``: the status byte."""
    return numfmt.integer(status_byte(ctl, port))


def status_byte(ctl: Controller, port: Port) -> int:
    """The status byte: program running (bit 7) and echo (bit 0)."""
    return (0x80 if ctl.threads.running else 0) | (1 if port.echo else 0)


def _format_setting(rest: str) -> tuple[int, int] | None:
    arg = rest.strip()
    if arg == "?":
        return None
    try:
        return numfmt.parse_format(arg)
    except ValueError:
        raise CommandRejected(6) from None


@command("PF")
def position_format(ctl: Controller, rest: str, port: Port) -> str | None:
    """``PF``: the position format (``PF ?`` answers it)."""
    fmt = _format_setting(rest)
    if fmt is None:
        return numfmt.decimal(ctl.pf[0] + ctl.pf[1] / 10, 2, 1)
    ctl.pf = fmt
    return None


@command("VF")
def variable_format(ctl: Controller, rest: str, port: Port) -> str | None:
    """``VF``: the variable format (``VF ?`` answers it)."""
    fmt = _format_setting(rest)
    if fmt is None:
        return numfmt.decimal(ctl.vf[0] + ctl.vf[1] / 10, 2, 1)
    ctl.vf = fmt
    return None


@command("LZ")
def leading_zeros(ctl: Controller, rest: str, port: Port) -> str | None:
    """``LZ``: leading zeros kept (0) or dropped (1)."""
    arg = rest.strip()
    if arg == "?":
        return numfmt.integer(ctl.lz)
    if arg not in ("0", "1"):
        raise CommandRejected(6)
    ctl.lz = arg == "1"
    return None


@command("EO")
def echo(ctl: Controller, rest: str, port: Port) -> str | None:
    """``EO``: echo on this port."""
    arg = rest.strip()
    if arg == "?":
        return numfmt.integer(port.echo)
    if arg not in ("0", "1"):
        raise CommandRejected(6)
    if port.kind == "serial":  # Ethernet never echoes
        port.echo = arg == "1"
    return None


@command("TM")
def sample_time(ctl: Controller, rest: str, port: Port) -> str | None:
    """``TM``: the servo sample time in µs."""
    arg = rest.strip()
    if arg == "?":
        return numfmt.integer(ctl.tm)
    if not arg:
        return None
    value = evaluate(arg, operands(ctl))
    if not 250 <= value <= 5000:  # 125 µs is for 1–2 axis models only
        raise CommandRejected(6)
    if any(a.profiling for a in ctl.axes):
        raise CommandRejected(7)
    ctl.tm = round(value / 31.25) * 31.25
    return None


@command("CN")
def configure(ctl: Controller, rest: str, port: Port) -> str | None:
    """``CN``: the switch and input polarities (each −1, 0 or 1; ``?`` answers one)."""
    parts = [p.strip() for p in rest.split(",")]
    out = []
    for i, p in enumerate(parts[:5]):
        if p == "?":
            out.append(numfmt.integer(ctl.cn[i]))
        elif p:
            value = evaluate(p, operands(ctl))
            if value not in (-1, 0, 1):
                raise CommandRejected(6)
            ctl.cn[i] = value
    return ",".join(out) if out else None


# -- messages, variables, arrays ---------------------------------------------------------------


@command("MG")
def message(ctl: Controller, rest: str, port: Port) -> str:
    """``MG``: a message of strings, operands and formatted numbers."""
    return render(rest, operands(ctl), ctl.vf, not ctl.lz).text


@command("DM")
def dimension(ctl: Controller, rest: str, port: Port) -> None:
    """``DM``: dimension arrays."""
    for item in rest.split(","):
        m = _DM.match(item.strip())
        if not m:
            raise CommandRejected(55)
        name, size = m.group(1), int(m.group(2))
        if not 1 <= size <= 16000:
            raise CommandRejected(6)
        if sum(len(a) for a in ctl.arrays.values()) + size > 24000:
            raise CommandRejected(66)
        if name not in ctl.arrays and len(ctl.arrays) >= 30:
            raise CommandRejected(67)
        ctl.arrays[name] = [0.0] * size


@command("DA")
def deallocate(ctl: Controller, rest: str, port: Port) -> None:
    """``DA``: deallocate arrays (``DA *`` all of them)."""
    for item in rest.split(","):
        name = item.strip().rstrip("[]")
        if name in ("*", "*[]"):
            ctl.arrays.clear()
            ctl.variables.clear()
            continue
        ctl.arrays.pop(name, None)
        ctl.variables.pop(name, None)


# -- digital I/O -----------------------------------------------------------------------------------


def _bit(ctl: Controller, rest: str) -> int:
    n = int(evaluate(rest, operands(ctl)))
    if not 1 <= n <= 8:
        raise CommandRejected(6)
    return n


@command("SB")
def set_bit(ctl: Controller, rest: str, port: Port) -> None:
    """``SB``: set an output bit."""
    ctl.outputs |= 1 << (_bit(ctl, rest) - 1)
    ctl.plant.set_outputs(ctl.outputs)


@command("CB")
def clear_bit(ctl: Controller, rest: str, port: Port) -> None:
    """``CB``: clear an output bit."""
    ctl.outputs &= ~(1 << (_bit(ctl, rest) - 1))
    ctl.plant.set_outputs(ctl.outputs)


@command("OP")
def output_port(ctl: Controller, rest: str, port: Port) -> str | None:
    """``OP``: write the output port (``OP ?`` reads it)."""
    first = rest.split(",")[0].strip()
    if first == "?":
        return numfmt.integer(ctl.outputs)
    if not first:
        return None
    value = int(evaluate(first, operands(ctl)))
    if not 0 <= value <= 255:
        raise CommandRejected(6)
    ctl.outputs = value
    ctl.plant.set_outputs(value)
    return None


@command("AQ")
def analog_configuration(ctl: Controller, rest: str, port: Port) -> str | None:
    """AQ n,m: input n's range (1 ±5 V, 2 ±10 V, 3 0–5 V, 4 0–10 V; negative = differential)."""
    parts = [p.strip() for p in rest.split(",")]
    if len(parts) != 2 or not parts[0]:
        raise CommandRejected(50)
    n = int(evaluate(parts[0], operands(ctl)))
    if not 1 <= n <= 8:
        raise CommandRejected(6)
    if parts[1] == "?":
        return numfmt.integer(ctl.aq[n - 1])
    m = int(evaluate(parts[1], operands(ctl)))
    if abs(m) not in (1, 2, 3, 4):
        raise CommandRejected(6)
    ctl.aq[n - 1] = m
    return None


@command("TI")
def tell_inputs(ctl: Controller, rest: str, port: Port) -> str:
    """``TI``: the digital inputs."""
    arg = rest.strip()
    if arg not in ("", "0"):
        raise CommandRejected(6)
    return numfmt.integer(ctl.plant.digital_inputs() & 0xFF)


# -- data record and communication ---------------------------------------------------------------


@command("QR")
def query_record(ctl: Controller, rest: str, port: Port) -> bytes:
    """``QR``: one data record, of the named blocks."""
    blocks = rest.replace(" ", "")
    if blocks and not re.fullmatch(r"[A-HSTI]+", blocks):
        raise CommandRejected(1)
    return ctl.data_record(blocks).pack()


@command("QZ")
def record_geometry(ctl: Controller, rest: str, port: Port) -> str:
    """``QZ``: the record's geometry (axes, and the general, coordinated and axis block sizes)."""
    return f"{numfmt.integer(N_AXES)}, 52, 26, 36"


@command("DR")
def data_record_rate(ctl: Controller, rest: str, port: Port) -> str | None:
    """``DR``: the data record stream's period and handle."""
    parts = [p.strip() for p in rest.split(",")]
    ctx = operands(ctl)
    n0 = parts[0] if parts else ""
    n1 = parts[1] if len(parts) > 1 else ""
    if n0 == "?":
        return numfmt.integer(ctl.dr_samples)
    handle = ctl.dr_handle
    if n1:
        h = int(evaluate(n1, ctx))
        if not 0 <= h <= 7:
            raise CommandRejected(6)
        handle = h
    elif handle is None:
        if port.kind == "udp":
            handle = port.handle
        elif ctl.cf != "S":
            handle = "ABCDEFGH".find(ctl.cf)
    if n0:
        n = int(evaluate(n0, ctx))
        if n != 0 and not 2 <= n <= 30000:
            raise CommandRejected(6)
        if n and (handle is None or handle < 0 or ctl.handles.get(handle) is None
                  or ctl.handles[handle].kind != "udp"):
            raise CommandRejected(133)
        ctl.dr_samples = n
    ctl.dr_handle = handle
    return None


@command("CF")
def configure_unsolicited(ctl: Controller, rest: str, port: Port) -> None:
    """``CF``: where unsolicited messages go."""
    arg = rest.strip()
    if arg == "I":
        arg = port.letter
    if arg not in ("S", *"ABCDEFGH"):
        raise CommandRejected(6)
    ctl.cf = arg


@command("CW")
def copyright_and_msb(ctl: Controller, rest: str, port: Port) -> str | None:
    """``CW``: the copyright line; with operands, the MSB setting of unsolicited messages."""
    parts = [p.strip() for p in rest.split(",")]
    n0 = parts[0] if parts else ""
    if n0 in ("", "0") and not (len(parts) > 1 and parts[1]):
        return f"{MODEL} emulator (flea-hil-bridge), not Galil firmware"
    if n0 == "?":
        return numfmt.integer(ctl.cw)
    if n0:
        if n0 not in ("1", "2"):
            raise CommandRejected(6)
        ctl.cw = int(n0)
    if len(parts) > 1 and parts[1]:
        if parts[1] not in ("0", "1"):
            raise CommandRejected(6)
        ctl.cw_handshake = int(parts[1])
    return None


@command("WH")
def which_handle(ctl: Controller, rest: str, port: Port) -> str:
    """``WH``: which handle this port is."""
    return f"IH{port.letter}" if port.handle is not None else "RS232"


@command("TH")
def tell_handles(ctl: Controller, rest: str, port: Port) -> str:
    """``TH``: the controller's IP address and its handles' connections."""
    lines = ["CONTROLLER IP ADDRESS 127,0,0,1 ETHERNET ADDRESS 00-50-4C-20-40-30"]
    for h in range(8):
        p = ctl.handles.get(h)
        letter = "ABCDEFGH"[h]
        if p is None:
            lines.append(f"IH{letter} AVAILABLE")
        else:
            ip = p.peer[0].replace(".", ",")
            lines.append(f"IH{letter} {p.kind.upper()} PORT {p.local_port} TO IP ADDRESS "
                         f"{ip} PORT {p.peer[1]}")
    return "\r\n".join(lines)


@command("IH")
def internet_handles(ctl: Controller, rest: str, port: Port) -> None:
    """``IH``: close a handle (``IHA=>-1``…); opening outgoing connections is refused."""
    m = re.fullmatch(r"\s*([A-HSTN])\s*=>\s*(-[123])\s*", rest)
    if not m:
        raise CommandRejected(141)  # opening outgoing connections is not emulated
    which, kind = m.group(1), int(m.group(2))
    kinds = {-1: ("udp",), -2: ("tcp",), -3: ("udp", "tcp")}[kind]
    if which == "S":
        victims = [port]
    elif which in ("T", "N"):  # all handles of that kind but the sender
        victims = [p for p in ctl.handles.values() if p is not port and p.kind in kinds]
    else:
        p = ctl.handles.get("ABCDEFGH".index(which))
        victims = [p] if p is not None and p.kind in kinds else []
    for victim in victims:
        ctl.on_close_handle(victim, victim is port)


@command("ID")
def identify(ctl: Controller, rest: str, port: Port) -> str:
    """``ID``: the controller's identity (firmware, model, amplifier)."""
    return f"FW, {MODEL} {FIRMWARE}\r\nDMC, 4030, Rev 1\r\nAMP1, 43040, Rev 1"


@command("CI")
def clear_input(ctl: Controller, rest: str, port: Port) -> None:
    """``CI``: accepted; the half-received input of this port is dropped."""
    port.buffer.clear()
    port.overflow = False


@command("BN", "BP", "BV")
def burn(ctl: Controller, rest: str, port: Port) -> None:
    """Burning to flash: accepted; the emulator has no flash to survive a restart."""


@command("RS")
def reset(ctl: Controller, rest: str, port: Port) -> None:
    """``RS``: reset the controller to its power-on state."""
    ctl.reset()


# -- programs ------------------------------------------------------------------------------


@command("DL")
def download(ctl: Controller, rest: str, port: Port) -> object:
    """DL answers only after its terminator line (then ``::``), so nothing is sent now."""
    if ctl.threads.running:
        raise CommandRejected(17)
    port.download = []
    return NO_REPLY


@command("XQ")
def execute_program(ctl: Controller, rest: str, port: Port) -> None:
    """``XQ``: run the program from a label on a thread."""
    parts = [p.strip() for p in rest.split(",")]
    label = parts[0] if parts and parts[0] else ""
    thread = int(evaluate(parts[1], operands(ctl))) if len(parts) > 1 and parts[1] else 0
    if not 0 <= thread <= 7:
        raise CommandRejected(6)
    ctl.threads.start(label, thread)


@command("HX")
def halt_execution(ctl: Controller, rest: str, port: Port) -> None:
    """``HX``: halt a program thread (all of them with no operand)."""
    arg = rest.strip()
    if arg:
        ctl.threads.halt(int(evaluate(arg, operands(ctl))))
    else:
        ctl.threads.halt_all()


@command("LS")
def list_program(ctl: Controller, rest: str, port: Port) -> str:
    """``LS``: the program, with line numbers."""
    return "\r\n".join(f"{i} {line}" for i, line in enumerate(ctl.program))
