"""Galil expressions: evaluated strictly left to right, as the controller does.

``MG 1+2*3`` prints 9: there is no operator precedence, only parentheses. Operands are
numbers (decimal or ``$hex``), controller operands (``_TPA``, ``_TC``, ``_TI0``), functions
(``@ABS[x]``, ``@AN[2]``), ``TIME``, variables and array elements. Comparisons give 1 or 0,
which is what gclib's ``GMotionComplete`` relies on when it polls ``MG (_BGA=0)``.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from typing import Protocol

from .errors import CommandRejected
from .numfmt import quantize


class Context(Protocol):
    """What an expression may read from the controller."""

    def operand(self, name: str) -> float: ...  # "_TPA" → value; raises CommandRejected
    def function(self, name: str, arg: float) -> float: ...  # "AN", 2 → volts
    def variable(self, name: str) -> float: ...
    def array_element(self, name: str, index: float) -> float: ...
    def time(self) -> float: ...


_NUMBER = re.compile(r"\d+(?:\.\d*)?|\.\d+")
_HEX = re.compile(r"\$[0-9A-Fa-f]+(?:\.[0-9A-Fa-f]+)?")
_OPERAND = re.compile(r"_[A-Z]{2}(?:[A-H][0-9]?|[0-9]+|[A-H])?")
_NAME = re.compile(r"[A-Za-z][A-Za-z0-9]{0,7}")
_FUNC = re.compile(r"@([A-Z]{2,4})\[")
_OPS = ("<=", ">=", "<>", "+", "-", "*", "/", "&", "|", "=", "<", ">")


def _apply(op: str, a: float, b: float) -> float:
    if op == "+":
        return a + b
    if op == "-":
        return a - b
    if op == "*":
        return a * b
    if op == "/":
        if b == 0:
            raise CommandRejected(6)
        return a / b
    if op == "&":
        return float(int(a) & int(b))
    if op == "|":
        return float(int(a) | int(b))
    return float(
        {"=": a == b, "<": a < b, ">": a > b, "<=": a <= b, ">=": a >= b, "<>": a != b}[op]
    )


#: Pure math functions; I/O functions (@AN, @IN, @OUT) go to the context.
MATH: dict[str, Callable[[float], float]] = {
    "ABS": abs,
    "SIN": lambda d: math.sin(math.radians(d)),
    "COS": lambda d: math.cos(math.radians(d)),
    "TAN": lambda d: math.tan(math.radians(d)),
    "ATAN": lambda x: math.degrees(math.atan(x)),
    "ASIN": lambda x: math.degrees(math.asin(max(-1.0, min(1.0, x)))),
    "ACOS": lambda x: math.degrees(math.acos(max(-1.0, min(1.0, x)))),
    "SQR": lambda x: math.sqrt(abs(x)),
    "INT": lambda x: float(math.floor(x)),
    "FRAC": lambda x: x - math.floor(x),
    "RND": lambda x: float(math.floor(x + 0.5)),
    "COM": lambda x: float(~int(x) & 0xFFFFFFFF),
}


class Parser:
    """A cursor over one expression; ``evaluate`` consumes it all or raises."""

    def __init__(self, text: str, ctx: Context) -> None:
        self.s = text
        self.i = 0
        self.ctx = ctx

    def _skip(self) -> None:
        while self.i < len(self.s) and self.s[self.i] == " ":
            self.i += 1

    def evaluate(self) -> float:
        value = self.expression()
        self._skip()
        if self.i != len(self.s):
            raise CommandRejected(59 if self.s[self.i] in "()" else 1)
        return quantize(value)

    def expression(self) -> float:
        value = self.unary()
        while True:
            self._skip()
            op = next((o for o in _OPS if self.s.startswith(o, self.i)), None)
            if op is None:
                return value
            self.i += len(op)
            value = _apply(op, value, self.unary())

    def unary(self) -> float:
        self._skip()
        if self.s.startswith("-", self.i):
            self.i += 1
            return -self.unary()
        if self.s.startswith("(", self.i):
            self.i += 1
            value = self.expression()
            self._skip()
            if not self.s.startswith(")", self.i):
                raise CommandRejected(59)
            self.i += 1
            return value
        return self.atom()

    def _bracketed(self) -> float:
        value = self.expression()
        self._skip()
        if not self.s.startswith("]", self.i):
            raise CommandRejected(55)
        self.i += 1
        return value

    def atom(self) -> float:
        s, i = self.s, self.i
        if i >= len(s):
            raise CommandRejected(50)
        m = _HEX.match(s, i)
        if m:
            self.i = m.end()
            whole, _, frac = m.group()[1:].partition(".")
            return int(whole, 16) + (int(frac, 16) / 16 ** len(frac) if frac else 0.0)
        m = _NUMBER.match(s, i)
        if m:
            self.i = m.end()
            return float(m.group())
        m = _OPERAND.match(s, i)
        if m:
            self.i = m.end()
            return self.ctx.operand(m.group())
        m = _FUNC.match(s, i)
        if m:
            self.i = m.end()
            arg = self._bracketed()
            name = m.group(1)
            if name in MATH:
                return MATH[name](arg)
            return self.ctx.function(name, arg)
        if s.startswith("TIME", i) and not (i + 4 < len(s) and s[i + 4].isalnum()):
            self.i = i + 4
            return self.ctx.time()
        m = _NAME.match(s, i)
        if m:
            self.i = m.end()
            if self.s.startswith("[", self.i):
                self.i += 1
                return self.ctx.array_element(m.group(), self._bracketed())
            return self.ctx.variable(m.group())
        raise CommandRejected(1)


def evaluate(text: str, ctx: Context) -> float:
    """Evaluate a whole expression string; raises CommandRejected with the TC code."""
    if not text.strip():
        raise CommandRejected(50)
    return Parser(text, ctx).evaluate()
