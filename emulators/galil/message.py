"""``MG``: the controller's message command, with its strings, formats and expressions.

Items are separated by commas and printed back to back; a number keeps its sign column, so
``MG "count",n`` prints ``count 5.0000``. A ``{…}`` prefix sets the format of the next item:
``{Fm.n}`` decimal, ``{Zm.n}`` decimal without leading blanks, ``{$m.n}`` hex, ``{Sn}`` the
number's bytes as text, ``{N}`` no CR/LF at the end; ``{P1}``/``{Ex}`` routing is accepted.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from . import numfmt
from .errors import CommandRejected
from .expression import Context, evaluate

MAX_STRING = 76
_FORMAT = re.compile(r"\{([FZ$])(-?\d+)(?:\.(\d))?\}|\{([NSPE])([0-9A-H]?)\}")


@dataclass
class Message:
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


def render(args: str, ctx: Context, vf: tuple[int, int], leading_zeros: bool) -> Message:
    """Build the text of ``MG args``."""
    out: list[str] = []
    newline = True
    for raw in split_items(args):
        item = raw.strip()
        if not item:
            raise CommandRejected(50)
        kind: str | None = None
        digits, decimals = vf
        while item.startswith("{"):
            m = _FORMAT.match(item)
            if not m:
                raise CommandRejected(53)
            if m.group(1):
                kind = m.group(1)
                digits = int(m.group(2))
                decimals = int(m.group(3) or 0)
                if not (1 <= abs(digits) <= 10 and decimals <= 4):
                    raise CommandRejected(53)
            elif m.group(4) == "N":
                newline = False
            elif m.group(4) == "S":
                kind = "S"
            item = item[m.end():].strip()
        if not item:
            continue
        if item.startswith('"'):
            if not item.endswith('"') or len(item) < 2:
                raise CommandRejected(52)
            text = item[1:-1]
            if len(text) > MAX_STRING or '"' in text:
                raise CommandRejected(52)
            out.append(text)
            continue
        value = evaluate(item, ctx)
        out.append(_format_number(value, kind, abs(digits), decimals, vf, leading_zeros))
    return Message("".join(out), newline)
