"""How a DMC-40x0 prints numbers (Galil Command Reference: PF, VF, LZ, MG formats).

Every number carries a sign column: a space where a positive number's sign would be
(`` 200``), ``-`` for a negative one. Position-type replies follow PF (default 10.0),
variables and ``MG`` follow VF (default 10.4), gains print two decimals and voltages four.
A negative format width prints two's-complement hexadecimal with a ``$`` (``PF-6.0``).
"""

from __future__ import annotations

import math

FRACTION = 1 / 65536  # the controller's fixed-point resolution (32.16)


def quantize(value: float) -> float:
    """Round to the controller's 1/65536 resolution, saturating at ±2,147,483,647."""
    if math.isnan(value):
        return 0.0
    value = max(-2147483648.0, min(2147483647.9999, value))
    return round(value * 65536) / 65536


def decimal(value: float, digits: int, decimals: int, leading_zeros: bool = False,
            sign_column: bool = True) -> str:
    """``digits``.``decimals`` decimal with the sign column; saturates when it does not fit."""
    text = f"{abs(value):.{decimals}f}"
    whole, _, frac = text.partition(".")
    if len(whole) > digits:
        whole, frac = "9" * digits, "9" * decimals
    if leading_zeros:
        whole = whole.rjust(digits, "0")
    body = whole + ("." + frac if decimals else "")
    negative = value < 0 and any(c not in "0." for c in body)
    return ("-" if negative else (" " if sign_column else "")) + body


def hexadecimal(value: float, digits: int, decimals: int = 0) -> str:
    """``$`` and two's-complement hex at ``digits`` nibbles (``$FFFFF6`` for −10)."""
    whole = math.floor(value)
    text = "$" + format(whole & ((1 << (4 * digits)) - 1), f"0{digits}X")
    if decimals:
        frac = int((value - whole) * (16 ** decimals))
        text += "." + format(frac, f"0{decimals}X")
    return text


def by_format(value: float, fmt: tuple[int, int], leading_zeros: bool = False) -> str:
    """Print per a PF/VF-style (digits, decimals) pair; negative digits mean hex."""
    digits, decimals = fmt
    if digits < 0:
        return hexadecimal(value, -digits, decimals)
    return decimal(value, digits, decimals, leading_zeros)


def integer(value: float) -> str:
    """Codes, bit fields and counts with the sign column (`` 4``)."""
    return decimal(round(value), 10, 0)


def gain(value: float) -> str:
    """KP/KI/KD replies (`` 6.00``)."""
    return decimal(value, 4, 2)


def volts(value: float) -> str:
    """TL/TK/TT/IT-style replies (`` 9.9982``)."""
    return decimal(value, 4, 4)


def parse_format(spec: str) -> tuple[int, int]:
    """``"10.4"`` → (10, 4); ``"-6.0"`` → (-6, 0); ``"5"`` → (5, 0)."""
    spec = spec.strip()
    whole, _, frac = spec.partition(".")
    digits = int(whole)
    decimals = int(frac) if frac else 0
    if not (-8 <= digits <= 10 and 0 <= decimals <= 4) or digits == 0:
        raise ValueError(spec)
    return digits, decimals
