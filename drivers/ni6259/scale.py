"""DAQmx custom scales: linear, map, polynomial and table, as ``nidaqmx.scale.Scale`` makes them.

A channel created with ``units=VoltageUnits.FROM_CUSTOM_SCALE`` and ``custom_scale_name``
reads in the scale's units: an LM35 at 10 mV/°C is a linear scale of slope 100, a load cell
a linear scale in newtons. DAQmx keeps created scales for the life of the process (until
saved in MAX), named, and refuses a second scale of the same name (−200356) or a channel
naming an unknown one (−200378); so does this registry. A channel's ``min_val``/``max_val``
are in scaled units and the card's range is chosen from their pre-scaled volts, which is why
every scale has a reverse.
"""

from __future__ import annotations

import threading
from collections.abc import Sequence

import numpy as np

from .constants import DAQmxErrors
from .errors import DaqError

_registry: dict[str, Scale] = {}
_lock = threading.Lock()


class Scale:
    """One named custom scale: ``forward`` volts → scaled units, ``reverse`` back."""

    def __init__(self, name: str, kind: str, scaled_units: str = "") -> None:
        self.name = name
        self.kind = kind
        self.scaled_units = scaled_units
        self.pre_scaled_units = "Volts"
        self.lin_slope = self.lin_y_intercept = 0.0
        self.map_pre_scaled_min = self.map_pre_scaled_max = 0.0
        self.map_scaled_min = self.map_scaled_max = 0.0
        self.poly_forward_coeff: list[float] = []
        self.poly_reverse_coeff: list[float] = []
        self.table_pre_scaled_vals: list[float] = []
        self.table_scaled_vals: list[float] = []

    def __repr__(self) -> str:
        return f"Scale(name={self.name!r}, kind={self.kind!r})"

    # -- nidaqmx's constructors ----------------------------------------------------------

    @staticmethod
    def create_lin_scale(scale_name: str, slope: float, y_intercept: float = 0.0,
                         pre_scaled_units=None, scaled_units: str | None = None) -> Scale:
        """Y = slope·x + y_intercept (DAQmxCreateLinScale)."""
        if slope == 0:
            raise DaqError("a linear scale cannot have a slope of zero",
                           DAQmxErrors.ZERO_SLOPE_LINEAR_SCALE)
        scale = Scale(scale_name, "linear", scaled_units or "")
        scale.lin_slope, scale.lin_y_intercept = float(slope), float(y_intercept)
        return _register(scale)

    @staticmethod
    def create_map_scale(scale_name: str, prescaled_min: float, prescaled_max: float,
                         scaled_min: float, scaled_max: float, pre_scaled_units=None,
                         scaled_units: str | None = None) -> Scale:
        """The line through (prescaled_min, scaled_min) and (prescaled_max, scaled_max)."""
        if prescaled_min == prescaled_max:
            raise DaqError("the pre-scaled minimum equals the maximum",
                           DAQmxErrors.PRE_SCALED_MIN_EQUAL_MAX)
        if scaled_min == scaled_max:
            raise DaqError("the scaled minimum equals the maximum",
                           DAQmxErrors.SCALED_MIN_EQUAL_MAX)
        scale = Scale(scale_name, "map", scaled_units or "")
        scale.map_pre_scaled_min, scale.map_pre_scaled_max = float(prescaled_min), float(
            prescaled_max)
        scale.map_scaled_min, scale.map_scaled_max = float(scaled_min), float(scaled_max)
        return _register(scale)

    @staticmethod
    def create_polynomial_scale(scale_name: str, forward_coeffs: Sequence[float],
                                reverse_coeffs: Sequence[float], pre_scaled_units=None,
                                scaled_units: str | None = None) -> Scale:
        """Y = Σ forward[i]·xⁱ; DAQmx needs the reverse too, to size the input range."""
        if not len(forward_coeffs):
            raise DaqError("no forward coefficients", DAQmxErrors.NO_FORWARD_POLY_SCALE_COEFFS)
        if not len(reverse_coeffs):
            raise DaqError("no reverse coefficients (Scale.calculate_reverse_poly_coeff "
                           "makes them)", DAQmxErrors.NO_REVERSE_POLY_SCALE_COEFFS)
        scale = Scale(scale_name, "polynomial", scaled_units or "")
        scale.poly_forward_coeff = [float(c) for c in forward_coeffs]
        scale.poly_reverse_coeff = [float(c) for c in reverse_coeffs]
        return _register(scale)

    @staticmethod
    def create_table_scale(scale_name: str, prescaled_vals: Sequence[float],
                           scaled_vals: Sequence[float], pre_scaled_units=None,
                           scaled_units: str | None = None) -> Scale:
        """Piecewise-linear through the pairs, extrapolated by the end segments as DAQmx."""
        pre, out = np.asarray(prescaled_vals, float), np.asarray(scaled_vals, float)
        if pre.size != out.size:
            raise DaqError("as many scaled as pre-scaled values are needed",
                           DAQmxErrors.TABLE_SCALE_NUM_PRE_SCALED_AND_SCALED_VALS_NOT_EQUAL)
        if pre.size < 2:
            raise DaqError("a table scale needs two points at least",
                           DAQmxErrors.FEWER_THAN_2_PRE_SCALED_VALS)
        if np.unique(pre).size != pre.size:
            raise DaqError("a pre-scaled value is repeated",
                           DAQmxErrors.REPEATED_NUMBER_IN_PRE_SCALED_VALUES)
        scale = Scale(scale_name, "table", scaled_units or "")
        scale.table_pre_scaled_vals, scale.table_scaled_vals = pre.tolist(), out.tolist()
        return _register(scale)

    @staticmethod
    def calculate_reverse_poly_coeff(forward_coeffs: Sequence[float], min_val_x: float = -5.0,
                                     max_val_x: float = 5.0, num_points_to_compute: int = 1000,
                                     reverse_poly_order: int = -1) -> list[float]:
        """The reverse polynomial by least squares over [min_val_x, max_val_x].

        As DAQmx's DAQmxCalculateReversePolyCoeff (order −1: that of the forward polynomial).
        """
        order = len(forward_coeffs) - 1 if reverse_poly_order < 0 else reverse_poly_order
        x = np.linspace(min_val_x, max_val_x, max(int(num_points_to_compute), order + 1))
        y = np.polynomial.polynomial.polyval(x, np.asarray(forward_coeffs, float))
        return np.polynomial.polynomial.polyfit(y, x, order).tolist()

    # -- the conversion ------------------------------------------------------------------

    def forward(self, x):
        """Pre-scaled (volts) to scaled units."""
        x = np.asarray(x, float)
        if self.kind == "linear":
            return self.lin_slope * x + self.lin_y_intercept
        if self.kind == "map":
            k = (self.map_scaled_max - self.map_scaled_min) / (
                self.map_pre_scaled_max - self.map_pre_scaled_min)
            return self.map_scaled_min + k * (x - self.map_pre_scaled_min)
        if self.kind == "polynomial":
            return np.polynomial.polynomial.polyval(x, self.poly_forward_coeff)
        return _interpolate(x, self.table_pre_scaled_vals, self.table_scaled_vals)

    def reverse(self, y):
        """Scaled units to pre-scaled volts (how DAQmx picks the range from min/max)."""
        y = np.asarray(y, float)
        if self.kind == "linear":
            return (y - self.lin_y_intercept) / self.lin_slope
        if self.kind == "map":
            k = (self.map_pre_scaled_max - self.map_pre_scaled_min) / (
                self.map_scaled_max - self.map_scaled_min)
            return self.map_pre_scaled_min + k * (y - self.map_scaled_min)
        if self.kind == "polynomial":
            return np.polynomial.polynomial.polyval(y, self.poly_reverse_coeff)
        return _interpolate(y, self.table_scaled_vals, self.table_pre_scaled_vals)


def _interpolate(x: np.ndarray, xs: Sequence[float], ys: Sequence[float]) -> np.ndarray:
    """Linear through the table, continued by its end segments beyond it."""
    order = np.argsort(xs)
    xa, ya = np.asarray(xs, float)[order], np.asarray(ys, float)[order]
    out = np.interp(x, xa, ya)
    low, high = x < xa[0], x > xa[-1]
    out = np.where(low, ya[0] + (x - xa[0]) * (ya[1] - ya[0]) / (xa[1] - xa[0]), out)
    return np.where(high, ya[-1] + (x - xa[-1]) * (ya[-1] - ya[-2]) / (xa[-1] - xa[-2]), out)


def _register(scale: Scale) -> Scale:
    with _lock:
        if scale.name in _registry:
            raise DaqError(f"a custom scale named {scale.name!r} exists already",
                           DAQmxErrors.CUSTOM_SCALE_NAME_USED)
        _registry[scale.name] = scale
    return scale


def find(name: str) -> Scale:
    """The scale a channel names (−200378 for one never created)."""
    with _lock:
        scale = _registry.get(name)
    if scale is None:
        raise DaqError(f"custom scale {name!r} does not exist",
                       DAQmxErrors.CUSTOM_SCALE_DOES_NOT_EXIST)
    return scale


def delete(name: str) -> None:
    """Forget a scale (what closing a DAQmx process does to unsaved scales)."""
    with _lock:
        _registry.pop(name, None)


__all__ = ["Scale", "delete", "find"]
