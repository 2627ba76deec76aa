"""The hybrid diagnoser: model-based detection and isolation, then the data-driven split.

Blocks go in as they arrive (live or from a recording); events come out: one ``detection``,
an ``ambiguity`` event each time the set of candidate faults shrinks, ``feature`` events for
what the data-driven stage measured, and one ``diagnosis`` at the end — the minimal
ambiguity set that explains everything seen. The prognoser takes a diagnosis naming a
progressing fault as its trigger.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from drivers.streams import SampleBlock, coalesce

from .frames import FrameBuilder, Frames, Wiring
from .models import NominalModel, kinematics
from .residuals import CHANNELS, ResidualGenerator
from .signatures import SignatureTable
from .tree import FeatureTable, eager_isolate, lazy_isolate
from .ztest import DetectionSettings, SymbolGenerator

#: After detection the model stage has this long to narrow the set before the features are
#: asked (most current symbols and slopes are in by then; thermal ones never are in a 30 s run).
ISOLATION_TIME = 10.0  # s
HISTORY_BEFORE_DETECTION = 5.0  # s of frames kept while no fault is detected
MODE_TIME = 2.0  # s after detection whose load decides the operating mode
FEATURE_WINDOW = 4.0  # s of 20 kHz data after detection the features are computed on
#: A: where a motor current counts as saturated, without a stand's torque limit to go by
#: (90 % of the amplifiers' 10 A); a stand whose controller limits the torque passes 90 % of
#: that limit (:func:`hil.online.diagnoser.saturation_current`)
SATURATION_CURRENT = 9.0


@dataclass(frozen=True)
class DiagnosisEvent:
    """One event of a diagnosis: detection, ambiguity, feature or diagnosis."""
    t: float
    kind: str  # "detection", "ambiguity", "feature", "diagnosis"
    text: str
    candidates: tuple[str, ...] = ()


@dataclass
class Diagnosis:
    """A diagnosis: when, its candidates, whether final, and the features asked."""
    detected_at: float | None = None
    candidates: list[str] = field(default_factory=list)
    final: bool = False
    features: list[tuple[str, str]] = field(default_factory=list)
    magnitudes: dict[str, str] = field(default_factory=dict)
    slopes: dict[str, str] = field(default_factory=dict)
    stuck: list[str] = field(default_factory=list)
    dead: list[str] = field(default_factory=list)  # sensors reading their zero (D)
    isolated_at: float | None = None  # when the set last shrank

    @property
    def nominal(self) -> bool:
        """Whether nothing was detected."""
        return self.detected_at is None

    def as_dict(self) -> dict:
        """The diagnosis as a plain dict (for JSON)."""
        return dict(self.__dict__)


class Diagnoser:
    """Online diagnosis of one test actuator from its driver streams."""

    def __init__(self, model: NominalModel, which: int = 1, wiring: Wiring | None = None,
                 table: SignatureTable | None = None, features: FeatureTable | None = None,
                 settings: DetectionSettings | None = None, lazy: bool = True,
                 saturation_current: float = SATURATION_CURRENT,
                 search: str = "best_first") -> None:
        self.model = model
        #: A: a motor that makes no torque has its servo hold the current here
        self.saturation_current = saturation_current
        self.which = which
        self.table = table or SignatureTable.shipped(which)
        if tuple(self.table.channels) != CHANNELS[which]:
            raise ValueError(f"signature table channels {self.table.channels} are not "
                             f"Model {which}'s {CHANNELS[which]}")
        self.features = features or FeatureTable.shipped()
        self.frames = FrameBuilder(wiring)
        self.residuals = ResidualGenerator(model, which, self.frames.dt)
        chans = CHANNELS[which]
        key = {c: f"m{which}.{c}" for c in chans}
        self.symbols = SymbolGenerator(
            chans, {c: model.sigma.get(key[c], 0.0) for c in chans},
            {c: model.slope_sigma.get(key[c], 0.0) for c in chans}, settings,
            {c: model.sigma.get(f"{key[c]}.centre", 0.0) for c in chans},
            {c: model.sigma.get(f"{key[c]}.per_newton", 0.0) for c in chans},
            {c: (model.sigma[f"{key[c]}.centre_per_agility"],
                 model.sigma.get(f"{key[c]}.per_agility", 0.0))
             for c in chans if f"{key[c]}.centre_per_agility" in model.sigma})
        #: the tree's mode: lazy (only the data's path, each feature when needed) or eager
        #: (the whole tree, grown by ``search``, every feature computed first)
        self.lazy = lazy
        self.search = search
        self.result = Diagnosis()
        self.events: list[DiagnosisEvent] = []
        self.t = 0.0
        self._history: list = []  # frames since a little before detection (feature input)
        self._split = False
        self._mode: str | None = None  # "" once fixed with no special mode

    # -- input ---------------------------------------------------------------------------------

    def add(self, block: SampleBlock) -> list[DiagnosisEvent]:
        """Feed one block; return the events it caused."""
        self.frames.add(block)
        frames = self.frames.take()
        if len(frames) == 0:
            return []
        self._history.append(frames)
        if len(self._history) > 200 and self.result.detected_at is None:
            # before a detection only the last seconds can matter (the features look from
            # a second before it on): keep 5 s, by time, whatever the chunks' size
            fr = Frames.join(self._history)
            self._history = [fr.select(fr.t >= fr.t[-1] - HISTORY_BEFORE_DETECTION)]
        new: list[DiagnosisEvent] = []
        for w in self.residuals.add(frames):
            self.t = w.t1
            for kind, fact in self.symbols.feed(w):
                new += self._fact(kind, fact)
            new += self._prune()
            r = self.result
            if (not self._split and r.detected_at is not None
                    and self.t - r.detected_at >= ISOLATION_TIME):
                new += self._data_driven()
        self.events += new
        return new

    def finish(self, cut_short: bool = False) -> list[DiagnosisEvent]:
        """End of data: settle the set and say the diagnosis.

        ``cut_short``: the run was stopped by its supervisor, so the last (partial) window is all
        the evidence there will be and one window confirms.
        """
        new: list[DiagnosisEvent] = []
        r = self.result
        for w in self.residuals.flush():  # the data after the last full window
            self.t = w.t1
            for kind, fact in self.symbols.feed(w, last=cut_short):
                new += self._fact(kind, fact)
            new += self._prune()
        for kind, fact in self.symbols.flush():
            new += self._fact(kind, fact)
        new += self._prune()
        if r.detected_at is not None and not self._split:
            new += self._data_driven()
        r.final = True
        if r.detected_at is None:
            text = "no fault detected"
        else:
            text = "diagnosis: " + " | ".join(self._label(f) for f in r.candidates)
        new.append(DiagnosisEvent(self.t, "diagnosis", text, tuple(r.candidates)))
        self.events += new
        return new

    # -- model stage ---------------------------------------------------------------------------

    def _fact(self, kind: str, fact) -> list[DiagnosisEvent]:
        r = self.result
        if kind == "detection":
            channel, mark = fact
            text = f"{channel} {mark}"
        elif kind == "symbol":
            r.magnitudes[fact.channel] = fact.magnitude
            text = f"{fact.channel} {fact.magnitude}"
        elif kind == "slope":
            r.slopes[fact.channel] = fact.slope
            text = f"{fact.channel} slope {fact.slope}"
        elif kind == "dead":
            r.dead.append(fact)
            text = f"{fact} reading dead (D)"
        else:
            r.stuck.append(fact)
            text = f"{fact} reading frozen (Z)"
        if r.detected_at is None:
            r.detected_at = self.t
            r.candidates = list(self.table.faults)
            return [DiagnosisEvent(self.t, "detection", f"fault detected: {text}",
                                   tuple(r.candidates))]
        return [DiagnosisEvent(self.t, "symbol", text, tuple(r.candidates))]

    def _prune(self) -> list[DiagnosisEvent]:
        r = self.result
        if r.detected_at is None:
            return []
        kept = self.table.prune(r.candidates, self.t, r.detected_at, r.magnitudes, r.slopes,
                                set(r.stuck), self.mode(), set(r.dead))
        if not kept:
            # nothing in the table explains it all: keep the set from before this fact
            # rather than say "no fault" about a detected fault
            return []
        if kept == r.candidates:
            return []
        r.candidates = kept
        r.isolated_at = self.t
        return [DiagnosisEvent(self.t, "ambiguity", "candidates: " + ", ".join(kept),
                               tuple(kept))]

    def mode(self) -> str | None:
        """The operating mode since detection (the median load decides).

        Fixed once MODE_TIME of data after the detection are in.
        """
        if self._mode is not None:
            return self._mode or None
        r = self.result
        if r.detected_at is None or not self._history:
            return None
        # judged on the frames up to the test time (not on whatever the last block brought),
        # so the mode is the same however the data were chunked
        fr = Frames.join(self._history)
        after = (fr.t >= r.detected_at) & (fr.t < min(self.t, r.detected_at + MODE_TIME))
        if not after.any():
            return None
        mode = self.table.mode_of(float(np.nanmedian(np.abs(fr["load"][after]))))
        if self.t - r.detected_at >= MODE_TIME:
            self._mode = mode or ""
        return mode

    # -- data-driven stage -----------------------------------------------------------------------

    def _data_driven(self) -> list[DiagnosisEvent]:
        self._split = True
        r = self.result
        if len(r.candidates) <= 1:
            return []
        out: list[DiagnosisEvent] = []

        def evaluate(feature: str) -> str | None:
            value = self.feature_value(feature)
            if value is None or not np.isfinite(value):
                return None
            level = self.features.features[feature].level(value)
            r.features.append((feature, level))
            out.append(DiagnosisEvent(self.t, "feature", f"{feature} = {value:.3g} ({level})",
                                      tuple(r.candidates)))
            return level

        if self.lazy:
            group, _ = lazy_isolate(list(r.candidates), self.features, evaluate)
        else:
            group, _ = eager_isolate(list(r.candidates), self.features, evaluate, self.search)
        if group != r.candidates:
            r.candidates = group
            r.isolated_at = self.t
            out.append(DiagnosisEvent(self.t, "ambiguity", "candidates: " + ", ".join(group),
                                      tuple(group)))
        return out

    def feature_value(self, feature: str) -> float | None:
        """A feature's value from the data since detection (None where it cannot say)."""
        if feature == "vibration_energy":
            return self.vibration_ratio()
        if feature == "current_saturation":
            return self.current_saturation(self.saturation_current)
        raise KeyError(f"no extractor for feature {feature!r}")

    def current_saturation(self, amps: float = SATURATION_CURRENT) -> float | None:
        """Longest time (s) the motor current sat at the amplifier's limit.

        Unbroken, from a second before detection on: a motor that makes no torque has its servo hold
        it there, where a stiff profile's reversals touch it for a frame or two.
        """
        r = self.result
        fr = Frames.join(self._history)
        m = (fr.t >= (r.detected_at or self.t) - 1.0) & (fr.t < self.t)
        i = fr["current"][m]
        if not np.isfinite(i).any():
            return None
        at = np.abs(np.nan_to_num(i)) >= amps
        longest = run = 0
        for flag in at:
            run = run + 1 if flag else 0
            longest = max(longest, run)
        return longest * self.frames.dt

    def vibration_ratio(self) -> float | None:
        """Nut vibration energy after detection over a healthy nut's at the same motion."""
        r = self.result
        t0 = (r.detected_at or self.t) + 0.5
        t1 = min(t0 + FEATURE_WINDOW, self.t)
        ta, va = self.frames.accel.window(t0, t1)
        fr = Frames.join(self._history)
        m = (fr.t >= t0) & (fr.t < t1)
        if ta.size < 1000 or m.sum() < 50:
            return None
        # the healthy nut moves as commanded: a frozen position reading or a stalled nut
        # must not change what "nominal" means
        v, _ = kinematics(fr["command"], self.frames.dt)
        v2 = float(np.nanmean(v[m] ** 2))
        c0, c1, c2 = self.model.vibration
        expected = c0 + c1 * v2 + c2 * v2 * float(np.nanmean(np.abs(fr["load"][m])))
        return float(np.mean(va ** 2) / max(expected, 1e-12))

    def _label(self, fault: str) -> str:
        sig = self.table.faults.get(fault)
        return sig.label if sig else fault


def diagnose(blocks: list[SampleBlock], model: NominalModel, which: int = 1,
             wiring: Wiring | None = None, chunk: float = 2.0,
             saturation_current: float = SATURATION_CURRENT, tree: str = "lazy",
             search: str = "best_first") -> tuple[Diagnosis, list[DiagnosisEvent]]:
    """Offline: every block of a recording in time order through one diagnoser.

    The blocks are first joined per stream into ``chunk``-second blocks: the diagnoser
    decides on its 0.5 s hops, whatever the blocks' size, and its cost is mostly per block.
    ``chunk=0`` feeds them as recorded.
    """
    if tree not in ("lazy", "eager"):
        raise ValueError(f"the tree's mode is lazy or eager, not {tree!r}")
    d = Diagnoser(model, which, wiring, saturation_current=saturation_current,
                  lazy=tree == "lazy", search=search)
    feed = coalesce(blocks, chunk) if chunk > 0 else sorted(blocks, key=lambda b: b.t_last)
    for block in feed:
        d.add(block)
    d.finish()
    return d.result, d.events
