"""The DMC-4030 emulator's core: state, servo time, line assembly and command dispatch.

A :class:`DMC4030` owns three :class:`~emulators.galil.axis.Axis` objects, an axis plant, the
interpreter state (variables, arrays, TC, formats, routing) and the servo clock. Links
(TCP handles, UDP handles, the serial pty, in-process callers) are :class:`Port` objects that
feed bytes to :meth:`DMC4030.receive` and get back exactly what the controller would put on
the wire. Time moves only through :meth:`advance_to` (a lockstep clock) or the real-time
thread of :meth:`start_realtime`; commands act at the current servo instant, so a ``QR``
and a ``TP`` read at the same instant agree.
"""

from __future__ import annotations

import logging
import re
import threading
import time
from collections.abc import Callable

import numpy as np

from drivers.galil.protocol import MAX_LINE, REVISION_REQUEST
from drivers.galil.record import AxisRecord, DataRecord

from . import numfmt, records, servo
from .axis import Axis
from .configuration import VECTOR_DEFAULTS
from .errors import CommandRejected
from .model import AXES, FIRMWARE, MODEL, N_AXES, NO_REPLY, PARAMETERS, Port
from .plant import AxisPlant, BuiltinAxisPlant
from .program import Threads

log = logging.getLogger(__name__)

#: The DMC-4030's program memory, in lines of at most MAX_LINE characters.
PROGRAM_LINES = 2000
#: The bytes that end or quote an instruction on the command line: CR, ``;``, ``"``, ``'``.
_SPECIAL = re.compile(rb"[\r;\"']")
_CR, _SEMICOLON, _QUOTE, _APOSTROPHE = b"\r;\"'"
_REVISION_TEXT = REVISION_REQUEST.decode("ascii")
#: What ends a program download: a backslash, or ^Z, ^Q, ^D.
_DL_ENDS = (b"\\", b"\x1a", b"\x11", b"\x04")
#: How a command line's commands are carried out: ``execute(controller, text, port)`` gives
#: the reply (None for ":", NO_REPLY for nothing) or raises CommandRejected.
Interpreter = Callable[["Controller", str, Port], object]


class Controller:
    """A Galil DMC-4030 in software, given its command table.

    :class:`DMC4030` is the one with the shipped table. Thread-safe: every entry point takes the
    lock.
    """

    def __init__(self, execute: Interpreter, plant: AxisPlant | None = None,
                 serial_number: int = 4030) -> None:
        #: the command table (``emulators.galil.commands.execute``), handed in: the table
        #: knows the controller, the controller only calls it
        self.execute = execute
        self.plant: AxisPlant = plant or BuiltinAxisPlant(N_AXES)
        self.serial_number = serial_number
        self.lock = threading.RLock()
        self.handles: dict[int, Port] = {}
        #: the record's handle-status bytes, kept with the handles (512 records a second)
        self.handle_status = [0] * 8
        self.serial_ports: list[Port] = []
        #: Closes an Ethernet handle for IH; the flag says it is the sender (close after its reply).
        self.on_close_handle: Callable[[Port, bool], None] = lambda port, sender: None
        self._realtime: threading.Thread | None = None
        self._stop_realtime = threading.Event()
        #: Python exceptions the interpreter turned into "?" (each one is a bug to fix).
        self.internal_errors = 0
        #: a plant with position-sensor faults says, per axis, how far the reading is off
        self._sensor_error = (plant.position_sensor_error
                              if getattr(plant, "position_sensor_faults", False) else None)
        self._records = np.zeros((0, N_AXES, len(servo.RECORD_FIELDS)), np.int64)
        self._monitors = np.zeros((0, 1 + N_AXES))
        #: a record's bytes for what the controller holds (inputs, outputs, handles, TC,
        #: threads), which changes only with a command
        self._record_bases: dict[tuple, np.ndarray] = {}
        self.reset()

    # -- state ---------------------------------------------------------------------------

    def reset(self) -> None:
        """Power-up state (RS): factory defaults, motors off, positions zero."""
        with self.lock:
            defaults = {spec["attr"]: spec["default"] for spec in PARAMETERS.values()}
            # RS clears the position counters, as at power-up: TP and RP read 0 where the
            # motors stand (the encoders keep counting, so the offsets absorb their counts)
            old = getattr(self, "axis_state", None)
            self.axis_state, self.axis_history = servo.new_axes(N_AXES)
            if old is not None:
                self.axis_state["offset"] = old["offset"] - old["tp"]
                self.axis_state["aux_offset"] = old["aux_offset"] - old["td"]
            self.axes = [Axis(i, defaults, self.axis_state[i], self.axis_history[i])
                         for i in range(N_AXES)]
            self.tm = 1000.0
            self.t = getattr(self, "t", 0.0)
            self.sample = getattr(self, "sample", 0)
            self.tc = 0
            self.variables: dict[str, float] = {}
            self.arrays: dict[str, list[float]] = {}
            self.pf = (10, 0)
            self.vf = (10, 4)
            self.lz = True
            self.cw = 2
            self.cw_handshake = 1
            self.cf = "S"
            self.cn = [-1.0, -1.0, -1.0, 0.0, 0.0]
            self.aq = [2] * 8  # analog input ranges: 2 = ±10 V
            self.outputs = 0
            self.dr_samples = 0
            self.dr_handle: int | None = None
            self.program: list[str] = []
            self.za = [0] * N_AXES  # ZA: the user variable of each axis's record block
            self.vector = {name: [value, value] for name, value in VECTOR_DEFAULTS.items()}
            self.ip_address = [127, 0, 0, 1]
            self.bz_time, self.bz_volts = 0, 0.0
            self.threads = Threads(self)
            self.plant.set_outputs(self.outputs)

    @property
    def dt(self) -> float:
        """Real servo period: TM 1000 is 976.5625 µs (a 1024 Hz sample clock)."""
        return self.tm / 1.024e6

    # -- time --------------------------------------------------------------------------

    def advance_to(self, t: float) -> None:
        """Run servo samples up to stand time ``t`` (the lockstep clock calls this)."""
        # One lock for the whole stretch: a command waits at most one host cycle's worth of
        # samples, and the servo does not pay for the lock a thousand times a second.
        with self.lock:
            while True:
                dt = self.dt
                n, end, after_one = 0, self.t, self.t + dt
                while end + dt <= t + 1e-12:
                    end += dt
                    n += 1
                if n == 0:
                    return
                # A running program or a position-sensor fault acts between two samples,
                # unless every program thread sleeps in a WT past the stretch's samples.
                if self._sensor_error is not None:
                    n, end = 1, after_one
                elif self.threads.running:
                    idle = self.threads.idle_samples()
                    if idle < n:
                        n = max(1, idle)
                        end = self.t + n * dt
                self._run(n, dt, end)

    def _run(self, n: int, dt: float, end: float) -> None:
        """``n`` servo samples on the plant (to servo time ``end``).

        Then the data records they took.
        """
        if self._sensor_error is not None:
            for k, axis in enumerate(self.axes):
                axis.sensor_error = self._sensor_error(k)
        # one sample at a time while a program runs lines (they may change what a record
        # shows between samples); a batch in which every thread sleeps is recorded compiled
        programs = self.threads.running and n == 1
        every = self.dr_samples if self.dr_handle is not None and not programs else 0
        if len(self._records) < n:
            self._records = np.zeros((n, N_AXES, len(servo.RECORD_FIELDS)), np.int64)
            self._monitors = np.zeros((n, 1 + N_AXES))
        first = self.sample
        m = self.plant.run_samples(self.axis_state, self.axis_history, n, dt, first, every,
                                   self._records, self._monitors)
        self.t = end
        self.sample += n
        if self.threads.running:
            self.threads.step()
        port = self.handles.get(self.dr_handle) if self.dr_handle is not None else None
        if port is None:  # no record is read, so none draws its current monitors' noise
            return
        if programs:
            if self.dr_samples and self.sample % self.dr_samples == 0:
                port.push(self.full_record())
        elif m:
            numbers = np.arange(first + every - first % every, first + n + 1, every)
            monitors = self._monitors[:m]
            volts = self.plant.monitor_volts(monitors[:, 1:], monitors[:, 0])
            for record in self._pack_records(numbers, self._records[:m], volts):
                port.push(record)

    def start_realtime(self, clock) -> None:
        """Run the servo on its own thread against a real-time clock (``hil emulate``)."""
        if self._realtime is not None:
            return
        self._stop_realtime.clear()

        def run() -> None:
            while not self._stop_realtime.is_set():
                self.advance_to(clock.now())
                time.sleep(0.001)

        self._realtime = threading.Thread(target=run, name="dmc4030-servo", daemon=True)
        self._realtime.start()

    def stop_realtime(self) -> None:
        """Stop the real-time servo thread."""
        self._stop_realtime.set()
        if self._realtime is not None:
            self._realtime.join(timeout=2.0)
            self._realtime = None

    # -- ports and handles ------------------------------------------------------------------

    def open_handle(self, port: Port) -> bool:
        """Give an Ethernet connection a free handle; False when all eight are taken."""
        with self.lock:
            for h in range(8):
                if h not in self.handles:
                    port.handle = h
                    self.handles[h] = port
                    self.handle_status[h] = 2 if port.kind == "tcp" else 1
                    return True
            return False

    def close_handle(self, port: Port) -> None:
        """Free the handle ``port`` held."""
        with self.lock:
            if port.handle is not None and self.handles.get(port.handle) is port:
                del self.handles[port.handle]
                self.handle_status[port.handle] = 0
                if self.dr_handle == port.handle:
                    self.dr_samples = 0
                    self.dr_handle = None
            port.closed = True

    def attach_serial(self, port: Port) -> None:
        """Take a serial port's commands (echo on, the serial default)."""
        with self.lock:
            port.echo = True  # EO1 is the serial default
            self.serial_ports.append(port)

    # -- bytes in, bytes out ----------------------------------------------------------------

    def receive(self, data: bytes, port: Port) -> bytes:
        r"""Feed bytes from a link; return the reply bytes for every instruction they end.

        An instruction ends at ``;`` or CR (outside a ``"`` string or a ``'`` comment) and is
        carried out at once, so ``TPA;`` with no CR is answered. Every instruction, an empty
        one included, earns one ``:``/``?``: ``TPA;`` then CR is ``<data>\r\n::``, the
        second colon that clients sending ``cmd;\r`` drain. LF is ignored, so CR LF ends one
        instruction. A program download (after ``DL``) takes whole CR-ended lines.
        """
        out = bytearray()
        with self.lock:
            if port.echo and port.kind == "serial":
                out += data
            pos, size = 0, len(data)
            while pos < size:
                if port.download is not None:
                    cr = data.find(b"\r", pos)
                    self._collect(data[pos:] if cr < 0 else data[pos:cr], port)
                    if cr < 0:
                        break
                    pos = cr + 1
                    out += self._end_instruction(port)
                    continue
                m = _SPECIAL.search(data, pos)
                if m is None:
                    self._collect(data[pos:], port)
                    break
                at = m.start()
                ch = data[at]
                if ch == _CR or (ch == _SEMICOLON and not (port.quoted or port.comment)):
                    self._collect(data[pos:at], port)
                    pos = at + 1
                    out += self._end_instruction(port)
                    continue
                if ch == _QUOTE and not port.comment:
                    port.quoted = not port.quoted
                elif ch == _APOSTROPHE and not (port.quoted or port.comment):
                    port.comment = not (bytes(port.buffer) + data[pos:at]).strip()
                self._collect(data[pos:at + 1], port)
                pos = at + 1
        return bytes(out)

    def _end_instruction(self, port: Port) -> bytes:
        raw = bytes(port.buffer)
        port.buffer.clear()
        port.quoted = port.comment = False
        if port.overflow:
            port.overflow = False
            self.tc = 5
            return b"?"
        return self._instruction(raw, port)

    @staticmethod
    def _collect(chunk: bytes, port: Port) -> None:
        """Append part of a line; a lone LF is dropped, past 80 characters the line is lost.

        A program download is held to the DMC-4030's program memory the same way: a line
        past 80 characters, or a line past the 2000th, is dropped and the download ends with
        error 60 at its terminator, so a download that never ends costs one line of memory.
        """
        if b"\n" in chunk:
            chunk = chunk.replace(b"\n", b"")
        if port.overflow:
            return
        if len(port.buffer) + len(chunk) <= MAX_LINE:
            port.buffer += chunk
        elif port.download is None:
            port.overflow = True
            port.buffer.clear()
        else:
            end = min((i for i in (chunk.find(t) for t in _DL_ENDS) if i >= 0), default=-1)
            port.download_error = 60
            port.buffer.clear()
            if end >= 0:  # keep the terminator: the download ends when this line does
                port.buffer += chunk[end:end + 1]

    def _instruction(self, raw: bytes, port: Port) -> bytes:
        r"""Carry out one instruction and give its reply: ``:``, ``?`` or data then ``\r\n:``."""
        if port.download is not None:
            return self._download_line(raw, port)
        if not raw.isascii():
            self.tc = 1
            return b"?"
        s = raw.decode("ascii").strip()
        if not s or s[0] == "'":  # an empty instruction, or NO's ' form
            return b":"
        if s.startswith(_REVISION_TEXT):
            return f"{MODEL} {FIRMWARE}\r\n:".encode()
        try:
            reply = self.execute(self, s, port)
        except CommandRejected as exc:
            self.tc = exc.code
            return b"?"
        except Exception:  # an emulator bug must not take the link down with it
            log.exception("internal error on %r", s)
            self.internal_errors += 1
            self.tc = 1
            return b"?"
        if reply is NO_REPLY:
            return b""
        if reply is None:
            return b":"
        if isinstance(reply, bytes):
            return reply + b":"
        return reply.encode("ascii", "replace") + b"\r\n:"

    def _download_line(self, raw: bytes, port: Port) -> bytes:
        assert port.download is not None
        text = raw.decode("ascii", "replace")
        end = text.find("\\")
        if end < 0:
            for ch in ("\x1a", "\x11", "\x04"):
                end = text.find(ch) if end < 0 else end
        if end >= 0:
            if text[:end]:
                self._download_append(text[:end], port)
            program, port.download = port.download, None
            error, port.download_error = port.download_error, 0
            if error:
                self.tc = error
                return b"??"
            self.program = program
            return b"::"
        self._download_append(text, port)
        return b""

    @staticmethod
    def _download_append(line: str, port: Port) -> None:
        assert port.download is not None
        if len(port.download) >= PROGRAM_LINES or len(line) > MAX_LINE:
            port.download_error = 60  # "too many lines": the rest is not kept
        else:
            port.download.append(line)

    def unsolicited(self, text: str) -> None:
        """Emit program output where CF routes it, high bit set under CW1."""
        data = text.encode("ascii", "replace")
        if self.cw == 1:
            data = bytes(b | 0x80 for b in data)
        if self.cf == "S":
            targets = list(self.serial_ports)
        else:
            port = self.handles.get("ABCDEFGH".index(self.cf))
            targets = [port] if port is not None else []
        for port in targets:
            port.push(data)

    # -- the data record ------------------------------------------------------------------

    def full_record(self) -> bytes:
        """The whole 190-byte record now, as DR sends it."""
        rows = np.zeros((1, N_AXES, len(servo.RECORD_FIELDS)), np.int64)
        servo.record_all(self.axis_state, rows[0])
        volts = np.array([[self.plant.analog_input(k + 1) for k in range(N_AXES)]])
        return self._pack_records(np.array([self.sample]), rows, volts)[0]

    def _pack_records(self, numbers: np.ndarray, rows: np.ndarray,
                      analog_volts: np.ndarray) -> list[bytes]:
        """Records of samples ``numbers``.

        From the axes' :data:`servo.RECORD_FIELDS` and their analog inputs (volts); the rest is what
        the controller holds now.
        """
        held = (self.plant.digital_inputs(), self.outputs, tuple(self.handle_status), self.tc,
                self.threads.mask())
        base = self._record_bases.get(held)
        if base is None:
            if len(self._record_bases) > 64:  # a program toggling outputs: keep it small
                self._record_bases.clear()
            base = self._record_bases[held] = records.template(*held)
        user = np.array(self.za, dtype=np.int64)
        out = np.empty((numbers.size, records.SIZE), np.uint8)
        records.pack(base, numbers, rows, analog_volts, user, records.AXIS_OFFSETS,
                     records.AXIS_WIDTHS, out)
        raw = out.tobytes()
        size = records.SIZE
        return [raw[i * size : (i + 1) * size] for i in range(numbers.size)]

    def data_record(self, blocks: str = "") -> DataRecord:
        """The record as ``QR`` returns it now (``blocks`` like ``"ABCI"``; empty = all)."""
        want = blocks or "ABCSTI"
        plant = self.plant
        rec = DataRecord(
            sample_number=self.sample & 0xFFFF,
            has_general="I" in want,
            has_s="S" in want,
            has_t="T" in want,
        )
        rec.inputs[0] = plant.digital_inputs() & 0xFF
        rec.outputs[0] = self.outputs & 0xFF
        rec.handle_status = list(self.handle_status)
        rec.error_code = self.tc
        rec.thread_status = self.threads.mask()
        for k, axis in enumerate(self.axes):
            if axis.letter not in want:
                continue
            rec.axes[axis.letter] = AxisRecord(
                status=axis.status_word(),
                switches=axis.record_switches(),
                stop_code=axis.stop_code,
                reference_position=round(axis.rp),
                motor_position=axis.reported_tp,
                position_error=axis.te,
                aux_position=axis.td,
                velocity_x64=int(axis.tv * 64),
                torque_code=max(-32768, min(32767, round(axis.tt * 3276.8))),
                analog_code=max(-32768, min(32767, round(plant.analog_input(k + 1) * 3276.8))),
                user_variable=self.za[k],
            )
        return rec

    # -- helpers the command table uses --------------------------------------------------

    def axis_letters(self, mask: str) -> list[Axis]:
        """Axes named by a mask (``"AC"``); empty means all axes."""
        mask = mask.replace(" ", "").replace(",", "")
        if not mask:
            return list(self.axes)
        if not re.fullmatch(r"[A-H]+", mask):
            raise CommandRejected(1)
        out = []
        for letter in mask:
            if letter not in AXES:
                raise CommandRejected(4)
            out.append(self.axes[AXES.index(letter)])
        return out

    def format_position(self, value: float) -> str:
        """A position as ``PF`` formats it."""
        return numfmt.by_format(value, self.pf, not self.lz)

    def format_variable(self, value: float) -> str:
        """A variable as ``VF`` formats it."""
        return numfmt.by_format(value, self.vf, not self.lz)
