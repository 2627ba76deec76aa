"""``MG``: the controller's message command, with its strings, formats and expressions.

Items are separated by commas and printed back to back; a number keeps its sign column, so
``MG "count",n`` prints ``count 5.0000``. A ``{…}`` prefix sets the format of the next item:
``{Fm.n}`` decimal, ``{Zm.n}`` decimal without leading blanks, ``{$m.n}`` hex, ``{Sn}`` the
number's bytes as text, ``{N}`` no CR/LF at the end; ``{P1}``/``{Ex}`` routing is accepted.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from functools import lru_cache

from . import numfmt
from .errors import CommandRejected
from .expression import Context, compile_expression
from .numfmt import quantize

MAX_STRING = 76
_TRAILING = re.compile(r"\{[^{}]*\}$")
_FORMAT = re.compile(r"\{([FZ$])(-?\d+)(?:\.(\d))?\}|\{([NSPE])([0-9A-H]?)\}")


@dataclass
class Message:
    """One rendered ``MG`` line and whether it ends with a newline."""
    text: str
    newline: bool = True


def split_items(args: str) -> list[str]:
    """Split on commas outside quotes, brackets and parentheses."""
    items: list[str] = []
    depth = 0
    quoted = False
    start = 0
    for i, ch in enumerate(args):
        if ch == '"':
            quoted = not quoted
        elif not quoted:
            if ch in "([":
                depth += 1
            elif ch in ")]":
                depth -= 1
            elif ch == "," and depth == 0:
                items.append(args[start:i])
                start = i + 1
    if quoted:
        raise CommandRejected(52)
    items.append(args[start:])
    return items


def _format_number(value: float, kind: str | None, digits: int, decimals: int,
                   vf: tuple[int, int], leading_zeros: bool) -> str:
    if kind == "F":
        return numfmt.decimal(value, digits, decimals, leading_zeros)
    if kind == "Z":
        return numfmt.decimal(value, digits, decimals, False, sign_column=False)
    if kind == "$":
        return numfmt.hexadecimal(value, digits, decimals)
    if kind == "S":
        raw = int(value).to_bytes(6, "big", signed=True).lstrip(b"\x00")
        return raw.decode("ascii", "replace")
    return numfmt.by_format(value, vf, leading_zeros)


Item = tuple  # ("text", str) or ("number", kind, digits, decimals, compiled expression)


#: An item's number format: kind, digits and decimals (all None: the VF default).
Format = tuple[str | None, int | None, int | None]


@lru_cache(maxsize=1024)
def parse(args: str) -> tuple[tuple[Item, ...], bool]:
    """Parse ``MG`` arguments once into items and the newline flag (cached: hosts poll)."""
    items: list[Item] = []
    newline = True
    for raw in split_items(args):
        item = raw.strip()
        if not item:
            raise CommandRejected(50)
        (kind, digits, decimals), no_newline, item = _leading_formats(item)
        newline = newline and not no_newline
        trailing = _TRAILING.search(item) if not item.startswith('"') else None
        if trailing:  # the format may also follow the value: MG _BN{Z10.0}
            kind, digits, decimals = _number_format(_FORMAT.fullmatch(trailing.group()))
            item = item[: trailing.start()].strip()
        if not item:
            continue
        if item.startswith('"'):
            items.append(("text", _quoted(item)))
            continue
        items.append(("number", kind, digits, decimals, compile_expression(item)))
    return tuple(items), newline


def _leading_formats(item: str) -> tuple[Format, bool, str]:
    """The ``{…}`` formats before an item.

    Its number format, whether ``{N}`` suppressed the newline, and the rest of the item.
    """
    fmt: Format = (None, None, None)
    no_newline = False
    while item.startswith("{"):
        m = _FORMAT.match(item)
        if not m:
            raise CommandRejected(53)
        if m.group(1):
            fmt = _number_format(m)
        elif m.group(4) == "N":
            no_newline = True
        elif m.group(4) == "S":
            fmt = ("S", fmt[1], fmt[2])
        item = item[m.end():].strip()
    return fmt, no_newline, item


def _number_format(m: re.Match | None) -> Format:
    """``{Fn.m}``, ``{$n.m}`` or ``{Zn.m}``: digits 1…10 and up to 4 decimals (TC 53 else)."""
    if not m or not m.group(1):
        raise CommandRejected(53)
    digits, decimals = int(m.group(2)), int(m.group(3) or 0)
    if not (1 <= abs(digits) <= 10 and decimals <= 4):
        raise CommandRejected(53)
    return m.group(1), digits, decimals


def _quoted(item: str) -> str:
    """The text of a quoted item (TC 52 for an unclosed quote or a string too long)."""
    if not item.endswith('"') or len(item) < 2:
        raise CommandRejected(52)
    text = item[1:-1]
    if len(text) > MAX_STRING or '"' in text:
        raise CommandRejected(52)
    return text


def render(args: str, ctx: Context, vf: tuple[int, int], leading_zeros: bool) -> Message:
    """Build the text of ``MG args``."""
    items, newline = parse(args)
    out: list[str] = []
    for item in items:
        if item[0] == "text":
            out.append(item[1])
            continue
        _, kind, digits, decimals, fn = item
        value = quantize(fn(ctx))
        if digits is None:
            digits, decimals = vf
        out.append(_format_number(value, kind, abs(digits), decimals, vf, leading_zeros))
    return Message("".join(out), newline)
