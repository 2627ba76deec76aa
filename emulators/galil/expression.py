"""Galil expressions: evaluated strictly left to right, as the controller does.

``MG 1+2*3`` prints 9: there is no operator precedence, only parentheses. Operands are
numbers (decimal or ``$hex``), controller operands (``_TPA``, ``_TC``, ``_TI0``), functions
(``@ABS[x]``, ``@AN[2]``), ``TIME``, variables and array elements. Comparisons give 1 or 0,
which is what gclib's ``GMotionComplete`` relies on when it polls ``MG (_BGA=0)``.
"""

from __future__ import annotations

import math
import operator
import re
from collections.abc import Callable
from functools import lru_cache
from typing import Protocol

from .errors import CommandRejected
from .numfmt import quantize


class Context(Protocol):
    """What an expression may read from the controller."""

    def operand(self, name: str) -> float:
        """An operand's value (``_TPA``); an unknown one raises CommandRejected."""

    def function(self, name: str, arg: float) -> float:
        """A function's value (``AN``, 2 → volts)."""

    def variable(self, name: str) -> float:
        """A variable's value."""

    def array_element(self, name: str, index: float) -> float:
        """An array element's value."""

    def time(self) -> float:
        """``TIME``: the servo sample counter."""


_NUMBER = re.compile(r"\d+(?:\.\d*)?|\.\d+")
_HEX = re.compile(r"\$[0-9A-Fa-f]+(?:\.[0-9A-Fa-f]+)?")
_OPERAND = re.compile(r"_[A-Z]{2}(?:[A-H][0-9]?|[0-9]+|[A-H])?")
_NAME = re.compile(r"[A-Za-z][A-Za-z0-9]{0,7}")
_FUNC = re.compile(r"@([A-Z]{2,4})\[")
_OPS = ("<=", ">=", "<>", "+", "-", "*", "/", "&", "|", "=", "<", ">")


def _divide(a: float, b: float) -> float:
    if b == 0:
        raise CommandRejected(6)
    return a / b


def _compare(test: Callable[[float, float], bool]) -> Callable[[float, float], float]:
    return lambda a, b: 1.0 if test(a, b) else 0.0


_APPLY: dict[str, Callable[[float, float], float]] = {
    "+": operator.add,
    "-": operator.sub,
    "*": operator.mul,
    "/": _divide,
    "&": lambda a, b: float(int(a) & int(b)),
    "|": lambda a, b: float(int(a) | int(b)),
    "=": _compare(operator.eq),
    "<": _compare(operator.lt),
    ">": _compare(operator.gt),
    "<=": _compare(operator.le),
    ">=": _compare(operator.ge),
    "<>": _compare(operator.ne),
}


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


Compiled = Callable[[Context], float]


class Parser:
    """Turns one expression into a closure over a Context; parsed once, run many times.

    Clients poll the same few expressions (``MG _TPA``, ``MG (_BGA=0)``) thousands of times
    a second, so the text is parsed once and cached; only the closure runs per command.
    """

    def __init__(self, text: str) -> None:
        self.s = text
        self.i = 0

    def _skip(self) -> None:
        while self.i < len(self.s) and self.s[self.i] == " ":
            self.i += 1

    def parse(self) -> Compiled:
        """The whole expression, compiled; trailing text is an error."""
        fn = self.expression()
        self._skip()
        if self.i != len(self.s):
            raise CommandRejected(59 if self.s[self.i] in "()" else 1)
        return fn

    def expression(self) -> Compiled:
        """Operators left to right, as Galil evaluates them (no precedence)."""
        fn = self.unary()
        while True:
            self._skip()
            op = next((o for o in _OPS if self.s.startswith(o, self.i)), None)
            if op is None:
                return fn
            self.i += len(op)
            fn = _binary(_APPLY[op], fn, self.unary())

    def unary(self) -> Compiled:
        """A negated term, a function call or an atom."""
        self._skip()
        if self.s.startswith("-", self.i):
            self.i += 1
            inner = self.unary()
            return lambda ctx: -inner(ctx)
        if self.s.startswith("(", self.i):
            self.i += 1
            fn = self.expression()
            self._skip()
            if not self.s.startswith(")", self.i):
                raise CommandRejected(59)
            self.i += 1
            return fn
        return self.atom()

    def _bracketed(self) -> Compiled:
        fn = self.expression()
        self._skip()
        if not self.s.startswith("]", self.i):
            raise CommandRejected(55)
        self.i += 1
        return fn

    def atom(self) -> Compiled:
        """A number, operand, variable, array element or parenthesised expression."""
        s, i = self.s, self.i
        if i >= len(s):
            raise CommandRejected(50)
        m = _HEX.match(s, i)
        if m:
            self.i = m.end()
            whole, _, frac = m.group()[1:].partition(".")
            value = int(whole, 16) + (int(frac, 16) / 16 ** len(frac) if frac else 0.0)
            return lambda ctx: value
        m = _NUMBER.match(s, i)
        if m:
            self.i = m.end()
            number = float(m.group())
            return lambda ctx: number
        m = _OPERAND.match(s, i)
        if m:
            self.i = m.end()
            name = m.group()
            return lambda ctx: ctx.operand(name)
        m = _FUNC.match(s, i)
        if m:
            self.i = m.end()
            arg = self._bracketed()
            fname = m.group(1)
            if fname in MATH:
                math_fn = MATH[fname]
                return lambda ctx: math_fn(arg(ctx))
            return lambda ctx: ctx.function(fname, arg(ctx))
        if s.startswith("TIME", i) and not (i + 4 < len(s) and s[i + 4].isalnum()):
            self.i = i + 4
            return lambda ctx: ctx.time()
        m = _NAME.match(s, i)
        if m:
            self.i = m.end()
            vname = m.group()
            if self.s.startswith("[", self.i):
                self.i += 1
                index = self._bracketed()
                return lambda ctx: ctx.array_element(vname, index(ctx))
            return lambda ctx: ctx.variable(vname)
        raise CommandRejected(1)


def _binary(apply: Callable[[float, float], float], left: Compiled, right: Compiled) -> Compiled:
    return lambda ctx: apply(left(ctx), right(ctx))


@lru_cache(maxsize=4096)
def compile_expression(text: str) -> Compiled:
    """Parse once; raises CommandRejected (with the TC code) for a malformed expression."""
    if not text.strip():
        raise CommandRejected(50)
    return Parser(text).parse()


#: A bare decimal, the argument of nearly every command a host streams (``PAB=-12345``).
_LITERAL = re.compile(r"-?(?:\d+(?:\.\d*)?|\.\d+)")


def evaluate(text: str, ctx: Context) -> float:
    """Evaluate a whole expression string; raises CommandRejected with the TC code.

    A bare decimal is read directly: a 100 Hz setpoint stream sends a new one every cycle,
    so each would miss the compiled-expression cache and be parsed for nothing.
    """
    if _LITERAL.fullmatch(text):
        return quantize(float(text))
    return quantize(compile_expression(text)(ctx))
