"""Thermocouple EMF for the types DAQmx offers (B, E, J, K, N, R, S, T).

From the NIST ITS-90 reference functions (``data/thermocouples_its90.toml``).

The card measures volts; the driver turns a thermocouple channel's volts into °C with cold-
junction compensation, as DAQmx does: E_measured + E(T_cjc) = E(T), solved for T in the
table of :func:`emf_table` of the channel's type (:func:`drivers.ni6259.frames.scale_codes`
for type T, the stand's wiring; the card emulator goes the other way through the same table).
A channel configured as another type than the pair wired to it reads what DAQmx would read:
the wired pair's EMF through the configured type's function.
"""

from __future__ import annotations

import sys
from functools import lru_cache
from importlib import resources

import numpy as np

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

TYPES = "BEJKNRST"
#: The table step, °C: within 0.001 µV of the polynomials for type T (a thousandth of one
#: code on the ±0.1 V range), at a fraction of their cost.
STEP = 0.1


@lru_cache(maxsize=1)
def _functions() -> dict[str, list[dict]]:
    text = resources.files("drivers.ni6259").joinpath("data/thermocouples_its90.toml")
    data = tomllib.loads(text.read_text("utf-8"))
    return {k: data[k] for k in TYPES}


def temperature_range(kind: str = "T") -> tuple[float, float]:
    """The span of a type's reference function, °C."""
    pieces = _functions()[kind]
    return pieces[0]["range"][0], pieces[-1]["range"][1]


def reference_emf(temperature, kind: str = "T") -> np.ndarray:
    """EMF in volts at ``temperature`` °C (reference junction at 0 °C).

    From the ITS-90 polynomials themselves; outside the type's range the nearest piece is
    extrapolated.
    """
    t = np.asarray(temperature, dtype=float)
    out = np.zeros_like(t)
    pieces = _functions()[kind]
    for i, piece in enumerate(pieces):
        lo, hi = piece["range"]
        mask = (t >= lo) if i == len(pieces) - 1 else (t < hi)
        if i:
            mask &= t >= lo
        e = np.polynomial.polynomial.polyval(t, piece["coefficients"])
        if "exponential" in piece:
            a0, a1, a2 = piece["exponential"]
            e = e + a0 * np.exp(a1 * (t - a2) ** 2)
        out = np.where(mask, e, out)
    return out * 1e-3


@lru_cache(maxsize=len(TYPES))
def emf_table(kind: str = "T") -> tuple[np.ndarray, np.ndarray]:
    """A :data:`STEP` table of the type's reference function (°C, volts).

    Read the other way, volts to °C, it is the driver's inverse. Types B and R/S are not monotonic
    near 0 °C; the table keeps the rising part, where the inverse is defined.
    """
    lo, hi = temperature_range(kind)
    t = np.arange(lo, hi + STEP / 2, STEP)
    e = reference_emf(t, kind)
    rising = np.concatenate(([True], np.diff(e) > 0))
    start = int(np.flatnonzero(~rising)[-1]) + 1 if not rising.all() else 0
    return t[start:], e[start:]


def emf(temperature, kind: str = "T") -> np.ndarray:
    """EMF in volts at ``temperature`` °C, interpolated in :func:`emf_table`."""
    table_t, table_e = emf_table(kind)
    return np.interp(np.asarray(temperature, dtype=float), table_t, table_e)


@lru_cache(maxsize=64)
def cold_junction_emf(temperature: float, kind: str = "T") -> float:
    """E(T_cjc), volts: what a pair loses to its cold junction (one per terminal block)."""
    return float(reference_emf(temperature, kind))


def to_celsius(volts: np.ndarray, junction_emf: float | np.ndarray, kind: str = "T") -> np.ndarray:
    """Measured volts of a ``kind`` pair to °C, cold-junction compensated."""
    table_t, table_e = emf_table(kind)
    return np.interp(volts + junction_emf, table_e, table_t)


def from_code(codes: np.ndarray, kind: str, cjc: float, volts_per_code: float) -> np.ndarray:
    """°C from the card's codes exactly as the driver computes them.

    The compiled scaling for type T, the same interpolation for the rest; NaN where a code is NaN.
    """
    from . import frames

    codes = np.asarray(codes, dtype=np.float64)
    if kind == "T":
        out = np.empty((1, codes.size))
        table_t, table_e = emf_table()
        frames.scale_codes(codes.reshape(-1, 1), np.array([volts_per_code]),
                           np.zeros(1, np.int64), np.array([cold_junction_emf(float(cjc))]),
                           table_e, table_t, out)
        return out[0]
    return to_celsius(codes * volts_per_code, cold_junction_emf(float(cjc), kind), kind)


def to_code(celsius: np.ndarray, kind: str, cjc: float, volts_per_code: float) -> np.ndarray:
    """The codes a reading came from (its inverse).

    A °C reading kept as float32 is within a millionth of a code step of its own, so rounding the
    inverse finds the code exactly.
    """
    table_t, table_e = emf_table(kind)
    volts = np.interp(np.asarray(celsius, dtype=np.float64), table_t, table_e)
    return np.rint((volts - cold_junction_emf(float(cjc), kind)) / volts_per_code)


def warm_up() -> None:
    """Load the compiled scaling for the float codes :func:`from_code` passes.

    That is another specialisation of the compiled scaling than the live path's integer codes.
    A recording's writer checks every thermocouple block through it, so it loads it before it
    says ready: loaded at its first segment (seconds where numba's cache is cold) it held up
    the loop's next hand-over past the controller's watchdog. Reading a recording back uses it
    too.
    """
    from_code(np.zeros(2), "T", 25.0, 1e-5)
