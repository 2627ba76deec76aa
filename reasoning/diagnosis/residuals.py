"""Residual channels: what each model's observer says is off, one value per test window.

Model 1's current residual ``r_i = i − î`` is split, window by window, into the part that is
constant (``current_offset``, what a biased or drifting current sensor adds), the part that
follows the direction of motion (``current_friction``, what a jam or a spall adds: friction
always opposes the motion), and what neither explains (``current_shape``, an energy: a
failed motor or a lost position reading leaves a residual of no fixed sign). The temperature
residual is its window mean. Model 2's position innovation gives ``position`` and
``position_shape`` the same way, and its temperature residual ``temperature``.

The current split uses the frames that move, or are commanded to (``models.MOVING_SPEED``,
:func:`heading`): at rest and through a reversal the motor holds its load anywhere inside the
stiction band, which no model of friction predicts, and those frames were most of a nominal
window's unexplained energy (its spread across nominal windows was 0.026 A with them,
0.007 A without).

Signed channels give ``+``/``−`` symbols; energy channels give ``X``. Both are compared with
their nominal spread (fitted from nominal runs) by the Z-tests in :mod:`.ztest`; a window
also carries its mean load, since the current offset's spread grows with the load's current.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .frames import Frames
from .models import (
    MOVING_SPEED,
    NO_LOAD_FIT,
    SIGN_SPEED,
    NominalModel,
    ThermalObserver,
    force_rate,
    kinematics,
)

WINDOW = 4.0  # s of residuals kept for each test
HOP = 0.5  # s between tests
#: Test window of each channel, ending at the test time. The current channels need one full
#: reversal of the motion inside the window to tell an offset from a friction (a 0.25 Hz
#: profile reverses every 2 s); the others judge the last second.
LENGTH = {"current_offset": 4.0, "current_friction": 4.0, "current_shape": 4.0,
          "temperature": 1.0, "position": 1.0, "position_shape": 1.0}
W_FLAT = 1.0  # s of readings judged for a frozen sensor
#: What a dead sensor reads: its zero, within this mean absolute value over ``W_FLAT`` (the
#: encoder counts exactly; an analog line keeps its pickup and noise). A healthy sensor of a
#: moving actuator never reads this close to zero for a second: the housing is not at 0 °C, and
#: a moving nut draws its friction current.
DEAD_LEVEL = {"position": 1e-7, "current": 0.02, "temperature": 0.5}
#: s of motion each way a current window needs for its offset/friction split. 0.4 s (about
#: 40 frames a side) pins both; at 0.6 s (the earlier 15 % of the window), a failed motor
#: under a trapezoid's dwells, back-driven 0.55 s one way before the travel trip, left no
#: current residual to confirm the one window that had seen it.
EACH_WAY = 0.4
#: The first windows also hold the observers' start and the load being applied: not tested.
SETTLE = 1.0  # s
FIRST_FRAMES = 10  # frames before the first residual (the thermal start is their mean)
#: Channels whose test statistic is an energy (one-sided, symbol X) rather than a signed mean.
ENERGY = ("current_shape", "position_shape")
CHANNELS = {1: ("current_offset", "current_friction", "current_shape", "temperature"),
            2: ("position", "position_shape", "temperature")}


def heading(v: np.ndarray, v_cmd: np.ndarray) -> np.ndarray:
    """+1/−1 for the frames that move and their direction, else 0.

    Frames whose command moves (at ``MOVING_SPEED`` or faster) take its direction, else the nut's
    own if it moves: the frames the current split is made on. The command decides first so that a
    nut which stalls while commanded to move (a failed motor under a light load, its servo at the
    current limit) keeps its frames in the split: judged on the nut's speed alone, it had no current
    residual at all.
    """
    cmd = np.where(np.abs(np.nan_to_num(v_cmd)) >= MOVING_SPEED, np.sign(v_cmd), 0.0)
    own = np.where(np.abs(np.nan_to_num(v)) >= MOVING_SPEED, np.sign(v), 0.0)
    return np.where(cmd != 0, cmd, own)


@dataclass
class Window:
    """The test statistics of the windows ending at ``t1`` (each channel's own length)."""

    t1: float
    values: dict[str, float]
    flat: dict[str, bool]  # sensor readings that did not change at all (stuck candidates)
    moving: bool  # the position command moved during the window
    load: float = 0.0  # N, mean |load| over the current window (the offset's spread scales)
    #: m/s², RMS acceleration of the nut over the current window's moving frames: what the
    #: model leaves unexplained (stiction at reversals, the servo's own transients) grows
    #: with it, and a flight's motion has four to seven times a lab profile's
    agility: float = 0.0
    #: sensors reading their dead level (:data:`DEAD_LEVEL`) all window (while the command
    #: moves, for the position and the current)
    dead: dict[str, bool] = field(default_factory=dict)


class ResidualGenerator:
    """Streams frames through Model 1 or 2 and yields one :class:`Window` per hop."""

    def __init__(self, model: NominalModel, which: int = 1, dt: float = 0.01) -> None:
        if which not in CHANNELS:
            raise ValueError(f"model must be 1 or 2, not {which!r}")
        if which == 2 and not model.load_force:
            raise ValueError(NO_LOAD_FIT)
        self.model = model
        self.which = which
        self.channels = CHANNELS[which]
        self.dt = dt
        self.thermal = ThermalObserver(model.thermal if which == 1 else model.thermal_measured)
        self._tail: Frames | None = None  # frames kept for differences and the window
        self._tail_done = False
        self._buffer: dict[str, list[np.ndarray]] = {}
        self._next_t1: float | None = None
        self._x_hat: tuple[float, float] | None = None  # Model 2 observer state (x, v)

    # -- per-frame residuals ------------------------------------------------------------------

    def _residuals(self, fr: Frames, skip: int) -> dict[str, np.ndarray]:
        """Residuals of frames ``skip`` … ``len − 3`` of ``fr``.

        A frame's speed needs the next frame and its acceleration the next speed, so the last two
        wait for more. Every difference is then a central one, whatever size the chunks arrive in,
        and a run diagnosed live (blocks of 10 ms) gives the residuals its recording gives offline
        (joined into 2 s blocks) and the nominal fit assumed (whole runs). The stateful observers
        see each frame once.
        """
        v_all, a_all = kinematics(fr["position"], self.dt)
        part = slice(skip, len(fr) - 2)
        v, a = v_all[part], a_all[part]
        F = fr["load"][part]
        i_meas = fr["current"][part]
        T = fr["temperature"][part]
        first = float(np.nanmean(fr["temperature"][:10]))
        out = {"t": fr.t[part], "load": F, "position": fr["position"][part],
               "current": i_meas, "temperature": T, "command": fr["command"][part]}
        if self.which == 1:
            # the current split's inputs (Model 2 has no current residual to split)
            v_cmd, _ = kinematics(fr["command"], self.dt)
            out["sgn"] = np.tanh(v / SIGN_SPEED)
            out["heading"] = heading(v, v_cmd[part])
            out["acceleration"] = a
            i_hat = self.model.predict_current(v, a, F,
                                               force_rate(fr["load"], self.dt)[part])
            out["r_current"] = i_meas - i_hat
            heat_current = i_hat
        else:
            # eq. 6: the load from the load actuator's current, not the cell
            F = self.model.predict_load(fr["load_current"], fr["load_position"], self.dt,
                                        a_all)[part]
            out["r_position"] = self._position_innovation(fr["position"][part], i_meas, F)
            heat_current = i_meas
        T_hat = self.thermal.run(heat_current, np.abs(F * v), self.dt, first)
        out["r_temperature"] = T - T_hat
        return out

    def estimates(self, frames: Frames) -> dict[str, np.ndarray]:
        """The model's estimates beside what was measured, over a whole run (Fig. 9).

        ``t``, ``current`` and ``current_hat`` (Model 1) or ``position`` and ``position_hat`` (Model
        2), ``temperature`` and ``temperature_hat``. A generator of its own state: call it on a
        fresh one, not on one that is diagnosing.
        """
        out = self._residuals(frames, 0)
        est = {"t": out["t"], "temperature": out["temperature"],
               "temperature_hat": out["temperature"] - out["r_temperature"]}
        if self.which == 1:
            est.update(current=out["current"], current_hat=out["current"] - out["r_current"])
        else:
            est.update(position=out["position"],
                       position_hat=out["position"] - out["r_position"])
        return est

    def _position_innovation(self, x: np.ndarray, i: np.ndarray, F: np.ndarray) -> np.ndarray:
        """Model 2's mechanics driven by the measured current, corrected by the position.

        A Luenberger observer with poles near 6 rad/s, so a sensor that stops following the motion
        shows as a growing innovation, not a drifting estimate.
        """
        c_a, c_v, c_c, c_d, c_b, c_0 = self.model.current[:6]
        dt = self.dt
        l1, l2 = 12.0, 36.0
        if self._x_hat is None:
            start = x[np.isfinite(x)]
            self._x_hat = (float(start[0]) if start.size else 0.0, 0.0)
        xh, vh = self._x_hat
        out = np.empty(x.size)
        for k in range(x.size):
            e = x[k] - xh if np.isfinite(x[k]) else 0.0
            out[k] = e
            f = F[k] if np.isfinite(F[k]) else 0.0
            drive = f * vh >= 0
            load = c_d * f if drive else c_b * f
            # current not explained by friction and load accelerates the nut (c_a = A per m/s²);
            # the viscous term is implicit so the step is stable for any fitted c_v
            amps = i[k] if np.isfinite(i[k]) else 0.0
            push = amps - c_c * np.tanh(vh / SIGN_SPEED) - load - c_0
            vh = (vh + dt * (push / max(c_a, 1e-3) + l2 * e)) / (1.0 + dt * c_v / max(c_a, 1e-3))
            xh += dt * (vh + l1 * e)
        self._x_hat = (xh, vh)
        return out

    # -- windows --------------------------------------------------------------------------------

    def add(self, frames: Frames) -> list[Window]:
        """Take frames; the windows they complete."""
        if len(frames) == 0:
            return []
        fr = frames if self._tail is None else Frames.join([self._tail, frames])
        if len(fr) < (5 if self._tail_done else FIRST_FRAMES):
            # the first residuals wait for FIRST_FRAMES frames: the thermal observer starts
            # from their mean temperature, the same however the data were chunked
            self._tail = fr
            return []
        # a processed tail's frames were already turned into residuals except its last two
        skip = len(self._tail) - 2 if self._tail is not None and self._tail_done else 0
        res = self._residuals(fr, skip)
        self._tail = fr.select(slice(-4, None))
        self._tail_done = True
        for name, arr in res.items():
            self._buffer.setdefault(name, []).append(arr)
        return self._windows()

    def _joined(self) -> dict[str, np.ndarray]:
        joined = {k: np.concatenate(v) for k, v in self._buffer.items()}
        self._buffer = {k: [v] for k, v in joined.items()}
        return joined

    def _windows(self) -> list[Window]:
        data = self._joined()
        t = data["t"]
        if t.size == 0:
            return []
        if self._next_t1 is None:
            self._next_t1 = float(t[0]) + WINDOW + SETTLE
        out = []
        while self._next_t1 <= t[-1] + 1e-9:
            t1 = self._next_t1
            m = (t >= t1 - WINDOW - 1e-9) & (t < t1 - 1e-9)
            out.append(self._window(t1, {k: v[m] for k, v in data.items()}))
            self._next_t1 = t1 + HOP
        keep = t >= self._next_t1 - WINDOW - 1e-9
        self._buffer = {k: [v[keep]] for k, v in data.items()}
        return out

    def flush(self) -> list[Window]:
        """At the end of the data: one last window up to the last frame.

        If frames came after the last full one (a run cut short by a trip).
        """
        data = self._joined()
        t = data.get("t", np.zeros(0))
        if t.size == 0 or self._next_t1 is None:
            return []
        t1 = float(t[-1]) + self.dt
        if t1 - (self._next_t1 - HOP) < 2 * self.dt or t1 - float(t[0]) < 1.0:
            return []
        m = t >= t1 - WINDOW - 1e-9
        return [self._window(t1, {k: v[m] for k, v in data.items()})]

    def _window(self, t1: float, w: dict[str, np.ndarray]) -> Window:
        t = w["t"]

        def last(seconds: float) -> np.ndarray:
            return t >= t1 - seconds - 1e-9

        values: dict[str, float] = {}
        agility = 0.0
        if self.which == 1:
            r, sgn, way = w["r_current"], w["sgn"], w["heading"]
            good = np.isfinite(r) & np.isfinite(sgn) & (way != 0)
            # an offset and a friction can be told apart only if the motion went both ways
            # (for at least EACH_WAY seconds; a fraction of the window would also count
            # the frames at rest)
            each = EACH_WAY / self.dt
            both = good.sum() >= 50 and (way[good] > 0).sum() >= each and (
                way[good] < 0).sum() >= each
            if both:
                X = np.column_stack([np.ones(good.sum()), sgn[good]])
                coef, *_ = np.linalg.lstsq(X, r[good], rcond=None)
                values["current_offset"] = float(coef[0])
                values["current_friction"] = float(coef[1])
                values["current_shape"] = float(np.sqrt(np.mean((r[good] - X @ coef) ** 2)))
                if "acceleration" in w:  # (a window built by hand may not carry it)
                    agility = float(np.sqrt(np.mean(w["acceleration"][good] ** 2)))
            else:
                values.update(current_offset=np.nan, current_friction=np.nan,
                              current_shape=np.nan)
        else:
            e = w["r_position"][last(LENGTH["position"])]
            fine = np.isfinite(e)
            values["position"] = float(np.mean(e[fine])) if fine.any() else np.nan
            values["position_shape"] = (float(np.std(e[fine])) if fine.any() else np.nan)
        rt = w["r_temperature"][last(LENGTH["temperature"])]
        values["temperature"] = float(np.nanmean(rt)) if np.isfinite(rt).any() else np.nan
        flat, dead = {}, {}
        recent = last(W_FLAT)
        cmd = w["command"][recent]
        moving = bool(np.isfinite(cmd).any() and np.nanmax(cmd) - np.nanmin(cmd) > 5e-4)
        for sensor in ("position", "current", "temperature"):
            s = w[sensor][recent]
            full = bool(s.size >= 10 and np.isfinite(s).all())
            # frozen to the last bit: bin means of one repeated value differ by rounding only
            flat[sensor] = full and np.ptp(s) <= 1e-9 * max(1.0, float(np.abs(s).max()))
            # a still actuator may read zero counts and draw no current; no housing is at 0 °C
            dead[sensor] = (full and (moving or sensor == "temperature")
                            and float(np.mean(np.abs(s))) <= DEAD_LEVEL[sensor])
        F = np.abs(w["load"])
        load = float(np.nanmean(F)) if np.isfinite(F).any() else 0.0
        return Window(t1, values, flat, moving, load, agility, dead)

