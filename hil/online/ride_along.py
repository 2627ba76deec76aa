"""Diagnosis and prognosis riding along a run: both see every block the loop keeps.

The diagnoser (Model 1) watches the test actuator the load is coupled to. A ``[[coupling]]``
switch moves the load and the profile to the other actuator: the diagnoser of the first is
then finished where it stood (its result is kept as a segment) and a new one, with its
observers started afresh on the newly coupled actuator's own readings, watches from the
switch on — handing the old observer state over would start the new actuator's residuals
from another article's temperatures and position. When the ambiguity set has narrowed to
progressing faults only (a jam), the prognoser is armed and, once the housing crosses its
onset temperature, predicts the end of life on its worker thread; it keeps watching the
scenario's first actuator. Events go to the console, the recording and the status line.
"""

from __future__ import annotations

from collections.abc import Callable

from drivers.streams import SampleBlock
from hil.online.diagnoser import OnlineDiagnosis
from hil.online.prognoser import OnlinePrognosis, Schedule
from hil.scenario.config import Scenario
from reasoning.prognosis import PrognosisConfig


def prognosis_config(sc: Scenario) -> PrognosisConfig:
    """What the prognoser predicts: the crossing of a failure or stop temperature.

    In a run to failure the crossing of the failure temperature, with the article spread of that
    temperature (:class:`PrognosisConfig`'s defaults, the stand's); otherwise the crossing of the
    run's own stop temperature (a flight stopped at 60 °C), which is a set figure with no spread.
    """
    if sc.safety.failure_is_end:
        return PrognosisConfig(period=sc.profile.duty_period)
    return PrognosisConfig(threshold=sc.safety.temperature_abort, threshold_spread=0.0,
                           period=sc.profile.duty_period)


class Reasoning:
    """The reasoning a run carries: the diagnoser, the prognoser and their status and summary."""
    def __init__(self, sc: Scenario, recorder=None, say: Callable[[str], None] | None = None,
                 lockstep: bool = True, config: PrognosisConfig | None = None) -> None:
        self.say = say or (lambda text: None)
        self.config = config or prognosis_config(sc)
        self.stand = sc.stand
        self.recorder = recorder
        self.watched = sc.actuator
        self.diagnosis = self._diagnoser(sc.actuator)
        self._switches = list(sc.coupling)  # (stand time, actuator), in time order
        self._start: float | None = None
        #: the diagnoses of the actuators watched before a coupling switch
        self.segments: list[dict] = []
        self.prognosis = OnlinePrognosis(f"tc_housing_{sc.actuator}", self.config,
                                         Schedule(keep_all=lockstep), recorder,
                                         self._prediction)

    def _diagnoser(self, actuator: str) -> OnlineDiagnosis:
        return OnlineDiagnosis(self.stand, actuator, (1,), recorder=self.recorder,
                               show=self._diagnosis_event)

    def __call__(self, block: SampleBlock) -> None:
        """Feed a block to the diagnoser and the prognoser (and follow coupling switches)."""
        if self._start is None:
            self._start = block.t0
        if self._switches and block.t0 >= self._start + self._switches[0][0]:
            at, actuator = self._switches.pop(0)
            self._follow(actuator, self._start + at)
        self.diagnosis(block)
        self.prognosis(block)

    def _follow(self, actuator: str, t: float) -> None:
        """The load moved to ``actuator`` at stand time ``t``: watch it from now on."""
        self.diagnosis.finish(cut_short=True)
        self.segments.append({"actuator": self.watched, "until": t,
                              **self._diagnosis_of(self.diagnosis)})
        self.watched = actuator
        self.diagnosis = self._diagnoser(actuator)
        text = f"the diagnoser now watches the {actuator} actuator (observers restarted)"
        if self.recorder is not None:
            self.recorder.event(t, "diagnosis.follow", text)
        self.say(f"[cyan]diagnosis[/] t {t:7.1f} s: {text}")

    def _diagnosis_event(self, model: int, e) -> None:
        if e.kind in ("detection", "ambiguity", "feature", "diagnosis"):
            self.say(f"[cyan]diagnosis[/] t {e.t:7.1f} s: {e.text}")
        cands = set(e.candidates)
        if cands and cands <= set(self.config.fault_kinds):
            self.prognosis.confirm(sorted(cands)[0], e.t)

    def _prediction(self, p) -> None:
        lo, hi = p.eol_bounds
        self.say(f"[magenta]prognosis[/] t_p {p.t_p / 60:6.2f} min: EOL {p.eol_mean / 60:.2f} min "
                 f"(90 %: {lo / 60:.2f}–{hi / 60:.2f}), RUL {p.rul_mean / 60:.2f} min")

    def status(self) -> str:
        """The reasoning's status-line text."""
        d = self.diagnosis.result(1)
        if d.detected_at is None:
            text = "diag: nominal"
        else:
            text = "diag: " + ("|".join(d.candidates) if len(d.candidates) <= 2
                               else f"{len(d.candidates)} candidates")
        if self.prognosis.predictions:
            text += f"  RUL {self.prognosis.predictions[-1].rul_mean / 60:.1f} min"
        return text

    def finish(self, cut_short: bool = False) -> None:
        """Finish both: the diagnoser's last windows, the prognoser's pending predictions."""
        self.diagnosis.finish(cut_short)
        self.prognosis.finish()

    def summary(self) -> list[str]:
        """The reasoning's result as lines for the console."""
        d = self.diagnosis.result(1)
        lines = []
        for seg in self.segments:
            found = ("no fault detected" if seg["detected_at"] is None else
                     f"detected at {seg['detected_at']:.1f} s; ambiguity set "
                     f"{{{', '.join(seg['candidates'])}}}")
            lines.append(f"diagnosis of the {seg['actuator']} actuator until "
                         f"{seg['until']:.1f} s: {found}")
        whose = f" of the {self.watched} actuator" if self.segments else ""
        if d.detected_at is None:
            lines.append(f"diagnosis{whose}: no fault detected")
        else:
            lines.append(f"diagnosis{whose}: detected at {d.detected_at:.1f} s; final ambiguity "
                         f"set {{{', '.join(d.candidates)}}}")
        preds = self.prognosis.predictions
        if preds:
            last = preds[-1]
            lines.append(f"prognosis: {len(preds)} predictions from t_p "
                         f"{preds[0].t_p / 60:.2f} min; last EOL {last.eol_mean / 60:.2f} min")
        elif self.prognosis.prognoser.fault is None:
            lines.append("prognosis: not armed (no progressing fault diagnosed)")
        else:
            lines.append("prognosis: armed; the health feature did not reach its onset")
        return lines

    def diagnosis_dict(self) -> dict:
        """The diagnosis of the actuator watched last, with those watched before it."""
        return {**self._diagnosis_of(self.diagnosis), "actuator": self.watched,
                "segments": self.segments}

    @staticmethod
    def _diagnosis_of(online: OnlineDiagnosis) -> dict:
        d = online.result(1).as_dict()
        d["events"] = [{"t": e.t, "kind": e.kind, "text": e.text} for _, e in online.events]
        return d

    def prognosis_dict(self) -> dict:
        """The predictions as plain dicts for JSON."""
        out = []
        for p in self.prognosis.predictions:
            lo, hi = p.eol_bounds
            out.append({"t_p": p.t_p, "eol_mean": p.eol_mean, "eol_lower": lo, "eol_upper": hi,
                        "rul_mean": p.rul_mean, "crossing_fraction": p.crossing_fraction})
        return {"predictions": out, "skipped": self.prognosis.skipped,
                "failed": self.prognosis.failed,
                "onset_time": self.prognosis.prognoser.onset_time}
