"""The paper's Models 1 and 2 as observers on frames, with parameters fitted to nominal data.

Model 1 takes the position and the load as inputs and predicts the motor current and the
housing temperature:

* current (eq. 4 rearranged for the current): ``K_t i = J θ̈ + B θ̇ + τ_c sgn θ̇ + τ_L``, with the
  load torque through the screw taken with one efficiency when the motor drives the load and
  another when the load back-drives it. Written per metre of nut travel it is linear in its
  parameters: ``i = c_a ẍ + c_v ẋ + c_c sgn ẋ + c_d F⁺ + c_b F⁻ + c_0 + c_r Ḟ``. The last
  term is the load's rate: the motor's torque reaches the load cell through the coupling's
  compliance, and the card and the controller sample on their own clocks, so a load that
  changes shows in the current ahead of the cell. Lab profiles hold the load still and
  leave c_r near zero; a flight's load varies, and without it the current residual of a
  healthy flight followed Ḟ (correlation 0.65) and read as a fault.
* temperature (eq. 5, two nodes so the housing lags the winding):
  ``Ṫ_w = a_cu i² − b_wh (T_w − T_h)``, ``Ṫ_h = b_hw (T_w − T_h) + a_f |F ẋ| − b_ha (T_h − T_a)``,
  driven by the *predicted* current, so a current-sensor fault does not leak into the
  temperature residual while a jam (which really draws more current) does.

Model 2 takes the measured current and the load as inputs and predicts the position (the
same mechanics integrated forward, as a Luenberger observer on the measured position so it
cannot drift) and the temperature (the thermal model driven by the measured current).

``fit`` estimates both from nominal frames by least squares (scipy); ``save``/``load`` keep
them as JSON beside the recordings they came from.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

from .frames import Frames

#: Below this speed (m/s) the Coulomb term fades: the sign of a near-zero speed is noise.
SIGN_SPEED = 2.0e-3
#: Frames at least this fast (m/s; the Coulomb term at 96 % of its full value) are the ones the
#: current model is fitted and judged on. Slower, at rest and through a reversal, the motor
#: holds the load anywhere inside the stiction band and the switch between the driving and
#: the back-driven efficiency falls between two 10 ms frames: fitted with those frames, the
#: Coulomb current comes out high, the efficiencies' split low, and the friction residual of
#: a nominal window then follows the load.
MOVING_SPEED = 2.0 * SIGN_SPEED


def kinematics(position: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Velocity and acceleration by central differences (one frame of delay online)."""
    v = np.gradient(position, dt)
    a = np.gradient(v, dt)
    return v, a


def force_rate(force: np.ndarray, dt: float) -> np.ndarray:
    """Ḟ by central differences, the same delay as :func:`kinematics`."""
    return np.gradient(force, dt) if force.size > 1 else np.zeros_like(force)


def current_regressors(v: np.ndarray, a: np.ndarray, force: np.ndarray,
                       rate: np.ndarray | None = None) -> np.ndarray:
    """The current model's regressors: a, v, sign(v), the load driving or driven, 1, dF/dt."""
    drive = force * v >= 0
    rate = np.zeros_like(v) if rate is None else rate
    return np.column_stack([a, v, np.tanh(v / SIGN_SPEED), np.where(drive, force, 0.0),
                            np.where(drive, 0.0, force), np.ones_like(v), rate])


@dataclass
class ThermalParameters:
    """Model 1's thermal parameters: heat in, between the nodes and out."""
    a_cu: float = 0.05  # K/s per A² into the winding
    b_wh: float = 0.057  # 1/s, winding → housing
    b_hw: float = 0.0055  # 1/s, housing ← winding
    a_f: float = 0.004  # K/s per W of nut work into the housing
    b_ha: float = 0.0016  # 1/s, housing → ambient
    ambient: float = 25.0  # °C

    def vector(self) -> np.ndarray:
        """The five rates, in the order the thermal fit varies them."""
        return np.array([self.a_cu, self.b_wh, self.b_hw, self.a_f, self.b_ha])

    @classmethod
    def from_vector(cls, rates: np.ndarray, ambient: float) -> ThermalParameters:
        """The parameters the thermal fit found: :meth:`vector`'s rates and an ambient."""
        a_cu, b_wh, b_hw, a_f, b_ha = (float(r) for r in rates)
        return cls(a_cu, b_wh, b_hw, a_f, b_ha, ambient)


class ThermalObserver:
    """Two-node housing-temperature model stepped on frames; state kept between chunks."""

    def __init__(self, p: ThermalParameters) -> None:
        self.p = p
        self.t_w: float | None = None
        self.t_h = p.ambient

    def start(self, housing: float) -> None:
        """Start from a stand at rest: winding and housing at the measured housing."""
        self.t_w = self.t_h = housing

    def run(self, current: np.ndarray, work: np.ndarray, dt: float,
            first_reading: float) -> np.ndarray:
        """The housing temperature from ``current`` and ``work``, sample by sample."""
        if self.t_w is None:
            self.start(first_reading)
        assert self.t_w is not None
        p = self.p
        out = np.empty(current.size)
        t_w, t_h = self.t_w, self.t_h
        heat = p.a_cu * np.nan_to_num(current) ** 2
        friction = p.a_f * np.nan_to_num(work)
        for k in range(current.size):
            flow = t_w - t_h
            t_w += dt * (heat[k] - p.b_wh * flow)
            t_h += dt * (p.b_hw * flow + friction[k] - p.b_ha * (t_h - p.ambient))
            out[k] = t_h
        self.t_w, self.t_h = t_w, t_h
        return out


@dataclass
class NominalModel:
    """Everything fitted from nominal data: both models and the residual noise levels."""

    current: list[float] = field(
        default_factory=lambda: [0.2, 2.8, 0.1, 0.014, 0.012, 0.0, 0.0])
    thermal: ThermalParameters = field(default_factory=ThermalParameters)
    #: Model 2's thermal model (driven by the measured current) may differ a little
    thermal_measured: ThermalParameters = field(default_factory=ThermalParameters)
    #: vibration energy of a healthy nut: g² = v0 + v1 ẋ² + v2 ẋ² |F|, per window
    vibration: list[float] = field(default_factory=lambda: [1e-4, 1.0, 0.0])
    #: standard deviation of each test statistic on nominal windows, by channel name
    sigma: dict[str, float] = field(default_factory=dict)
    #: the same for the slope of each channel over the slope window
    slope_sigma: dict[str, float] = field(default_factory=dict)
    source: list[str] = field(default_factory=list)

    def save(self, path: str | Path) -> None:
        """Write the model as JSON."""
        Path(path).write_text(json.dumps(asdict(self), indent=1))

    @classmethod
    def load(cls, path: str | Path) -> NominalModel:
        """A model saved with :meth:`save`; a file that is not one is a ValueError."""
        try:
            data = json.loads(Path(path).read_text())
            current = list(data["current"])
            # a model fitted before the load-rate term had six parameters: its c_r is zero
            current += [0.0] * (7 - len(current))
            return cls(current=current,
                       thermal=ThermalParameters(**data["thermal"]),
                       thermal_measured=ThermalParameters(**data["thermal_measured"]),
                       vibration=list(data["vibration"]), sigma=dict(data["sigma"]),
                       slope_sigma=dict(data["slope_sigma"]), source=list(data.get("source", [])))
        except (OSError, KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"{path}: not a nominal-model file ({exc})") from None

    def predict_current(self, v: np.ndarray, a: np.ndarray, force: np.ndarray,
                        rate: np.ndarray | None = None) -> np.ndarray:
        """The current the model predicts for the motion and the load."""
        return current_regressors(v, a, force, rate) @ np.asarray(self.current)


def fit_current(runs: list[Frames], dt: float, settle: float = 1.0) -> np.ndarray:
    """The current model by least squares on the moving frames of nominal runs.

    Soft-L1, so the odd servo transient does not pull it; the moving frames are those at
    :data:`MOVING_SPEED` or faster.
    """
    rows, targets = [], []
    for fr in runs:
        v, a = kinematics(fr["position"], dt)
        X = current_regressors(v, a, fr["load"], force_rate(fr["load"], dt))
        keep = (np.isfinite(X).all(axis=1) & np.isfinite(fr["current"])
                & (fr.t > fr.t[0] + settle) & (np.abs(v) >= MOVING_SPEED))
        rows.append(X[keep])
        targets.append(fr["current"][keep])
    X, y = np.concatenate(rows), np.concatenate(targets)
    theta0, *_ = np.linalg.lstsq(X, y, rcond=None)
    scale = np.maximum(np.abs(X).max(axis=0), 1e-12)
    fit = least_squares(lambda th: (X / scale) @ th - y, theta0 * scale, loss="soft_l1",
                        f_scale=0.1)
    return fit.x / scale


def fit_thermal(runs: list[Frames], dt: float, currents: list[np.ndarray],
                start: ThermalParameters | None = None) -> ThermalParameters:
    """Fit the two-node model's rates by simulating every run and matching its housing."""
    p0 = start or ThermalParameters()
    ambient = float(np.nanmedian([np.nanmean(fr["temperature"][:50]) for fr in runs]))
    works = []
    for fr in runs:
        v, _ = kinematics(fr["position"], dt)
        works.append(np.abs(fr["load"] * v))
    step = 10  # simulate on 0.1 s steps: the time constants are tens of seconds

    def simulate(theta: np.ndarray) -> np.ndarray:
        p = ThermalParameters.from_vector(np.exp(theta), ambient)
        out = []
        for fr, i, w in zip(runs, currents, works, strict=True):
            obs = ThermalObserver(p)
            T = fr["temperature"]
            first = float(np.nanmean(T[:50]))
            n = (i.size // step) * step
            ic = np.sqrt(np.nanmean(np.nan_to_num(i[:n]).reshape(-1, step) ** 2, axis=1))
            wc = np.nanmean(np.nan_to_num(w[:n]).reshape(-1, step), axis=1)
            pred = obs.run(ic, wc, dt * step, first)
            meas = np.nanmean(T[:n].reshape(-1, step), axis=1)
            good = np.isfinite(meas)
            out.append(pred[good] - meas[good])
        return np.concatenate(out)

    fit = least_squares(simulate, np.log(p0.vector()), loss="soft_l1", f_scale=0.05,
                        max_nfev=200)
    return ThermalParameters.from_vector(np.exp(fit.x), ambient)


def fit_vibration(runs: list[Frames], accel: list[tuple[np.ndarray, np.ndarray]],
                  window: float = 1.0) -> list[float]:
    """Healthy vibration energy per window against ẋ² and ẋ²|F|.

    The nut's ball-pass energy grows with speed and with the load on the balls.
    """
    rows, targets = [], []
    for fr, (ta, va) in zip(runs, accel, strict=True):
        dt = float(np.median(np.diff(fr.t)))
        v, _ = kinematics(fr["position"], dt)
        for t0 in np.arange(fr.t[0] + 1.0, fr.t[-1] - window, window):
            m = (fr.t >= t0) & (fr.t < t0 + window)
            ma = (ta >= t0) & (ta < t0 + window)
            if m.sum() < 10 or ma.sum() < 100:
                continue
            v2 = float(np.nanmean(v[m] ** 2))
            rows.append([1.0, v2, v2 * float(np.nanmean(np.abs(fr["load"][m])))])
            targets.append(float(np.nanmean(va[ma] ** 2)))
    if not rows:
        raise ValueError("no accelerometer data in the nominal runs")
    fit = least_squares(lambda c: np.asarray(rows) @ c - targets, np.ones(3) * 1e-3,
                        bounds=(0, np.inf))
    return [float(c) for c in fit.x]
