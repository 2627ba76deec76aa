"""Embedded program threads: enough of the DMC language to run downloaded routines.

``DL`` stores a program; ``XQ #LABEL,n`` runs it on thread ``n`` (0–7) at the servo rate.
Each sample a thread runs lines until one blocks (``WT``, ``AM``, ``MC``) or a small budget
is spent, the way the controller interleaves threads. Control flow: labels, ``JP #L,cond``,
``JS #L`` / ``EN``, ``IF (cond)`` / ``ELSE`` / ``ENDIF``, ``WT ms``, ``AM``/``MC`` [axes].
Everything else goes through the command table; what a program line prints (``MG``, a
query) is unsolicited and goes where ``CF`` routes it. A failing line prints
``?<code> <line>`` and ends the thread, unless ``#CMDERR`` exists.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from drivers.galil.protocol import split_commands

from .errors import CommandRejected
from .expression import evaluate
from .operands import Operands

if TYPE_CHECKING:
    from .controller import Controller

LINES_PER_SAMPLE = 8
_LABEL = re.compile(r"^#([A-Za-z][A-Za-z0-9]{0,6})")


@dataclass
class Thread:
    """One program thread: where it is, what it waits on, its subroutine stack."""
    pc: int
    wait_until: int = 0
    wait_axes: str = ""
    stack: list[int] = field(default_factory=list)


class Threads:
    """The controller's program threads, run a few lines each servo sample."""
    def __init__(self, ctl: Controller) -> None:
        self.ctl = ctl
        self.threads: dict[int, Thread] = {}
        # the downloaded program, parsed once: its labels and each line's commands (a
        # watchdog polling every 25 ms runs a few lines forty times a second, all run long)
        self._parsed_program: list[str] | None = None
        self._labels: dict[str, int] = {}
        self._parts: list[list[str]] = []

    def _parsed(self) -> None:
        program = self.ctl.program
        if program is self._parsed_program:
            return
        self._parsed_program = program
        self._labels = {}
        for i, line in enumerate(program):
            m = _LABEL.match(line.strip())
            if m:
                self._labels[m.group(1)] = i
        self._parts = [[p.strip() for p in split_commands(line)] for line in program]

    @property
    def running(self) -> bool:
        """Whether any thread runs."""
        return bool(self.threads)

    def mask(self) -> int:
        """Bit n set for each running thread n (``_XQ``)."""
        return sum(1 << n for n in self.threads)

    def idle_samples(self) -> int:
        """Samples from now during which no thread can run a line.

        Every thread waits on a ``WT`` that ends later. The servo may run that many in one compiled
        batch (a watchdog polling every 25 ms would otherwise cost the per-sample path all run).
        """
        sample = self.ctl.sample
        waits = [t.wait_until - sample for t in self.threads.values()]
        if not waits or any(t.wait_axes for t in self.threads.values()) or min(waits) <= 0:
            return 0
        return min(waits)

    def line(self, n: int) -> int:
        """The line thread ``n`` is on (−1 when it is not running)."""
        t = self.threads.get(n)
        return t.pc if t else -1

    def labels(self) -> dict[str, int]:
        """The program's labels and their lines."""
        self._parsed()
        return self._labels

    def start(self, label: str, n: int) -> None:
        """``XQ``: start thread ``n`` at ``label``."""
        if n in self.threads:
            raise CommandRejected(19)
        if not self.ctl.program:
            raise CommandRejected(10)
        if label.isdigit():  # XQ n: start at a line number (EPICS sends XQ 0,0)
            pc = int(label)
            if pc >= len(self.ctl.program):
                raise CommandRejected(11)
        elif label:
            pc = self.labels().get(label.lstrip("#"))
            if pc is None:
                raise CommandRejected(10)
        else:
            pc = 0
        self.threads[n] = Thread(pc)

    def halt(self, n: int) -> None:
        """End thread ``n``."""
        self.threads.pop(n, None)

    def halt_all(self) -> None:
        """End every thread."""
        self.threads.clear()

    def step(self) -> None:
        """Run each thread's lines due in this sample."""
        for n in list(self.threads):
            t = self.threads.get(n)
            budget = LINES_PER_SAMPLE
            while t is not None and budget > 0 and n in self.threads:
                if not self._ready(t):
                    break
                if t.pc >= len(self.ctl.program):
                    self.threads.pop(n, None)
                    break
                budget -= 1
                self._run(n, t)

    def _ready(self, t: Thread) -> bool:
        if t.wait_until and self.ctl.sample < t.wait_until:
            return False
        t.wait_until = 0
        if t.wait_axes:
            axes = self.ctl.axis_letters(t.wait_axes.strip("*"))
            if any(a.profiling for a in axes):
                return False
            t.wait_axes = ""
        return True

    def _run(self, n: int, t: Thread) -> None:
        ctl = self.ctl
        self._parsed()
        line = ctl.program[t.pc]
        parts = self._parts[t.pc]
        t.pc += 1
        execute = ctl.execute
        for s in parts:
            if not s or s.startswith("'") or s.startswith("REM") or _LABEL.match(s):
                continue
            try:
                if not self._flow(n, t, s):
                    reply = execute(ctl, s, _PROGRAM_PORT)
                    if isinstance(reply, str):
                        ctl.unsolicited(reply + "\r\n")
            except CommandRejected as exc:
                ctl.tc = exc.code
                ctl.unsolicited(f"?{exc.code} {line.strip()}\r\n")
                handler = self.labels().get("CMDERR")
                if handler is None:
                    self.threads.pop(n, None)
                else:
                    t.pc = handler
                return
            if n not in self.threads or t.wait_until or t.wait_axes:
                return

    def _flow(self, n: int, t: Thread, s: str) -> bool:
        """Control-flow commands; True when handled here."""
        head = s[:2]
        if s.startswith("ENDIF") or s == "ELSE":
            if s == "ELSE":  # reached ELSE from the true branch: skip to ENDIF
                t.pc = self._skip_to(t.pc, ("ENDIF",))
            return True
        if head == "EN":
            if t.stack:
                t.pc = t.stack.pop()
            else:
                self.threads.pop(n, None)
            return True
        if head in ("JP", "JS"):
            target, _, cond = s[2:].partition(",")
            if cond and not evaluate(cond, Operands(self.ctl)):
                return True
            pc = self.labels().get(target.strip().lstrip("#"))
            if pc is None:
                raise CommandRejected(10)
            if head == "JS":
                if len(t.stack) >= 16:
                    raise CommandRejected(12)
                t.stack.append(t.pc)
            t.pc = pc
            return True
        if head == "IF":
            if not evaluate(s[2:], Operands(self.ctl)):
                t.pc = self._skip_to(t.pc, ("ELSE", "ENDIF"))
            return True
        if head == "WT":
            ms = evaluate(s[2:], Operands(self.ctl))
            t.wait_until = self.ctl.sample + max(1, round(ms * 1.024 * 1000 / self.ctl.tm))
            return True
        if head in ("AM", "MC"):
            t.wait_axes = s[2:].strip() or "*"
            return True
        return False

    def _skip_to(self, pc: int, ends: tuple[str, ...]) -> int:
        depth = 0
        program = self.ctl.program
        while pc < len(program):
            s = program[pc].strip()
            pc += 1
            if s.startswith("IF"):
                depth += 1
            elif s.startswith("ENDIF"):
                if depth == 0:
                    return pc
                depth -= 1
            elif s == "ELSE" and depth == 0 and "ELSE" in ends:
                return pc
        raise CommandRejected(63)


class _ProgramPort:
    """The port a program line runs on: no echo, output is unsolicited."""

    kind = "program"
    handle = None
    echo = False
    letter = "S"
    buffer = bytearray()
    download = None


_PROGRAM_PORT = _ProgramPort()
