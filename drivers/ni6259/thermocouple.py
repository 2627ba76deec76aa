"""Type T thermocouple EMF (NIST ITS-90 reference functions, 0 to 400 °C and −270 to 0 °C).

The card measures volts; the driver turns a thermocouple channel's volts into °C with cold-
junction compensation, as DAQmx does: E_measured + E(T_cjc) = E(T), solved for T in the
table of :func:`emf_table` (:func:`drivers.ni6259.frames.scale_codes`; the card emulator
goes the other way through the same table).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

# E(T) in µV, T in °C (ITS-90 type T, 0..400 °C)
_POSITIVE = (0.0, 3.8748106364e1, 3.3292227880e-2, 2.0618243404e-4, -2.1882256846e-6,
             1.0996880928e-8, -3.0815758772e-11, 4.5479135290e-14, -2.7512901673e-17)
# −270..0 °C
_NEGATIVE = (0.0, 3.8748106364e1, 4.4194434347e-2, 1.1844323105e-4, 2.0032973554e-5,
             9.0138019559e-7, 2.2651156593e-8, 3.6071154205e-10, 3.8493939883e-12,
             2.8213521925e-14, 1.4251594779e-16, 4.8768662286e-19, 1.0795539270e-21,
             1.3945027062e-24, 7.9795153927e-28)

_TABLE_T = np.linspace(-270.0, 400.0, 6701)


def reference_emf(temperature) -> np.ndarray:
    """Type T EMF in volts at ``temperature`` °C from the ITS-90 polynomials themselves."""
    t = np.asarray(temperature, dtype=float)
    pos = np.polynomial.polynomial.polyval(t, _POSITIVE)
    neg = np.polynomial.polynomial.polyval(t, _NEGATIVE)
    return np.where(t >= 0, pos, neg) * 1e-6


def emf(temperature) -> np.ndarray:
    """Type T EMF in volts at ``temperature`` °C (reference junction at 0 °C).

    Interpolated in a 0.1 °C table of the reference functions: within 0.001 µV of them (a
    thousandth of one code on the ±0.1 V range) at a fraction of the polynomials' cost.
    """
    return np.interp(np.asarray(temperature, dtype=float), _TABLE_T, _TABLE_E)


@lru_cache(maxsize=64)
def cold_junction_emf(temperature: float) -> float:
    """E(T_cjc), volts: what a pair loses to its cold junction (one per terminal block)."""
    return float(emf(temperature))


_TABLE_E = reference_emf(_TABLE_T)


def emf_table() -> tuple[np.ndarray, np.ndarray]:
    """The 0.1 °C table :func:`emf` interpolates (°C, volts); read the other way, volts to
    °C, it is the driver's inverse (well under 0.01 °C in range)."""
    return _TABLE_T, _TABLE_E
