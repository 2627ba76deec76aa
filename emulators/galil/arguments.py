"""The argument forms the DMC-4030's axis commands share: ``A=expr``, ``*=expr``, ``e1,e2,e3``."""

from __future__ import annotations

import re

from .errors import CommandRejected
from .model import AXES, N_AXES

_ASSIGN_AXIS = re.compile(r"^([A-H*])\s*=\s*(.*)$")


def fields(rest: str) -> list[tuple[int, str]]:
    """``A=expr``, ``*=expr``, or positional ``e1,e2,e3``: (axis index, text) pairs."""
    rest = rest.strip()
    m = _ASSIGN_AXIS.match(rest)
    if m:
        letter, value = m.groups()
        if letter == "*":
            return [(k, value) for k in range(N_AXES)]
        if letter not in AXES:
            raise CommandRejected(4)
        return [(AXES.index(letter), value)]
    parts = rest.split(",") if rest else []
    if len(parts) > N_AXES:
        raise CommandRejected(4)
    return [(k, p.strip()) for k, p in enumerate(parts) if p.strip()]
