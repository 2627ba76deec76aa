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

Model 2 takes the measured currents of the test and the load actuator as inputs and predicts
the position (the same mechanics integrated forward, as a Luenberger observer on the measured
position so it cannot drift) and the temperature (the thermal model driven by the measured
current). The load on the screw comes from the load actuator, as in the paper's eq. 6, not
from the load cell: the load motor holds the load through its own screw, and the cell between
the two nuts carries the load motor's force less the load side's inertia and friction,
``F = g_d i_L⁺ + g_b i_L⁻ + g_a ÿ + g_v ẏ + g_c sgn ẏ + g_0 + g_t ẍ`` with ``y`` the load
nut's own travel (its encoder) and ``x`` the test nut's. The load motor's current is taken
with one gain when it drives and another when it is back-driven (its screw's two
efficiencies); the last term is the coupling's own mass, which the test side accelerates.
The load side's motion is its own, not the test nut's: through the coupling's compliance
the two differ at every hard change of direction, and a load taken with the test nut's
acceleration missed 50 N of a healthy flight's load (13 N with the load's own). With it
Model 2 needs neither the load cell nor Model 1's current prediction, and a fault of the
cell does not reach it.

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
#: What Model 2 says of a nominal model fitted before eq. 6.
NO_LOAD_FIT = ("this nominal model has no load-current fit (eq. 6), which Model 2 needs: "
               "refit it with `hil campaign fit`")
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


def load_regressors(i_load: np.ndarray, y: np.ndarray, dt: float,
                    a_test: np.ndarray) -> np.ndarray:
    """Eq. 6's regressors: the load motor's current driving or driven, ÿ, ẏ, sgn ẏ, 1, ẍ.

    ``y`` is the load nut's travel. The split is by the sign of ``i_load · ẏ`` (which sign is
    the load motor driving depends on how the stand mounts it, and the fit's two gains take
    either), faded as the Coulomb term is below :data:`SIGN_SPEED`: at rest the screw holds
    the load anywhere between its two efficiencies, and a hard split on a speed that is only
    noise flipped a held 300 N load by 70 N from frame to frame (a position spread four
    times the nominal one on a trapezoid's dwells).
    """
    v, a = kinematics(y, dt)
    drive = 0.5 * (1.0 + np.tanh(np.sign(i_load) * v / SIGN_SPEED))
    return np.column_stack([drive * i_load, (1.0 - drive) * i_load, a, v,
                            np.tanh(v / SIGN_SPEED), np.ones_like(v), a_test])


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
    #: Model 2's load from the load actuator (eq. 6): g_d, g_b, g_a, g_v, g_c, g_0, g_t
    #: (see :func:`load_regressors`); empty in a model fitted before eq. 6
    load_force: list[float] = field(default_factory=list)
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
                       load_force=list(data.get("load_force", [])),
                       vibration=list(data["vibration"]), sigma=dict(data["sigma"]),
                       slope_sigma=dict(data["slope_sigma"]), source=list(data.get("source", [])))
        except (OSError, KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"{path}: not a nominal-model file ({exc})") from None

    def predict_current(self, v: np.ndarray, a: np.ndarray, force: np.ndarray,
                        rate: np.ndarray | None = None) -> np.ndarray:
        """The current the model predicts for the motion and the load."""
        return current_regressors(v, a, force, rate) @ np.asarray(self.current)

    def predict_load(self, i_load: np.ndarray, y: np.ndarray, dt: float,
                     a_test: np.ndarray) -> np.ndarray:
        """The load on the screw (N) from the load actuator's current and travel (eq. 6)."""
        if not self.load_force:
            raise ValueError(NO_LOAD_FIT)
        return load_regressors(i_load, y, dt, a_test) @ np.asarray(self.load_force)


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
    return _robust_fit(np.concatenate(rows), np.concatenate(targets), 0.1)


def _robust_fit(X: np.ndarray, y: np.ndarray, f_scale: float) -> np.ndarray:
    """Linear least squares, then soft-L1 from there (residuals past ``f_scale`` count less).

    The columns are scaled to their largest value first, so the robust step is not steered
    by their units.
    """
    theta0, *_ = np.linalg.lstsq(X, y, rcond=None)
    scale = np.maximum(np.abs(X).max(axis=0), 1e-12)
    fit = least_squares(lambda th: (X / scale) @ th - y, theta0 * scale, loss="soft_l1",
                        f_scale=f_scale)
    return fit.x / scale


def fit_load_force(runs: list[Frames], dt: float, settle: float = 1.0) -> np.ndarray:
    """Eq. 6's load model by least squares: the load cell from the load motor's current.

    On the moving frames, as :func:`fit_current`, and soft-L1 for the same reason.
    """
    rows, targets = [], []
    for fr in runs:
        v, a = kinematics(fr["position"], dt)
        X = load_regressors(fr["load_current"], fr["load_position"], dt, a)
        keep = (np.isfinite(X).all(axis=1) & np.isfinite(fr["load"])
                & (fr.t > fr.t[0] + settle) & (np.abs(v) >= MOVING_SPEED))
        rows.append(X[keep])
        targets.append(fr["load"][keep])
    X, y = np.concatenate(rows), np.concatenate(targets)
    if y.size == 0:
        raise ValueError("no moving frames with the load actuator's current to fit eq. 6 on")
    return _robust_fit(X, y, 5.0)


def fit_thermal(runs: list[Frames], dt: float, currents: list[np.ndarray],
                start: ThermalParameters | None = None,
                loads: list[np.ndarray] | None = None) -> ThermalParameters:
    """Fit the two-node model's rates by simulating every run and matching its housing.

    ``loads`` are the forces its friction work is taken with (N, one array per run; the load
    cell's where not given).
    """
    p0 = start or ThermalParameters()
    ambient = float(np.nanmedian([np.nanmean(fr["temperature"][:50]) for fr in runs]))
    works = []
    for k, fr in enumerate(runs):
        v, _ = kinematics(fr["position"], dt)
        works.append(np.abs((fr["load"] if loads is None else loads[k]) * v))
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
