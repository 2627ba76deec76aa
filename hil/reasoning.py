"""Diagnosis and prognosis riding along a run: both see every block the loop keeps.

The diagnoser (Model 1) watches the scenario's test actuator; when its ambiguity set has
narrowed to progressing faults only (a jam), the prognoser is armed and, once the housing
crosses its onset temperature, predicts the end of life on its worker thread. Events go to
the console, the recording and the status line.
"""

from __future__ import annotations

from collections.abc import Callable

from drivers.streams import SampleBlock
from reasoning.prognosis import PrognosisConfig

from .config import Scenario
from .diagnosis import OnlineDiagnosis
from .prognosis import OnlinePrognosis, Schedule


class Reasoning:
    def __init__(self, sc: Scenario, recorder=None, say: Callable[[str], None] | None = None,
                 lockstep: bool = True, config: PrognosisConfig | None = None) -> None:
        self.say = say or (lambda text: None)
        self.config = config or PrognosisConfig(threshold=sc.safety.temperature_abort,
                                                period=sc.profile.duty_period)
        self.diagnosis = OnlineDiagnosis(sc.stand, sc.actuator, (1,), recorder=recorder,
                                         show=self._diagnosis_event)
        self.prognosis = OnlinePrognosis(f"tc_housing_{sc.actuator}", self.config,
                                         Schedule(keep_all=lockstep), recorder,
                                         self._prediction)

    def __call__(self, block: SampleBlock) -> None:
        self.diagnosis(block)
        self.prognosis(block)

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
        self.diagnosis.finish(cut_short)
        self.prognosis.finish()

    def summary(self) -> list[str]:
        d = self.diagnosis.result(1)
        lines = []
        if d.detected_at is None:
            lines.append("diagnosis: no fault detected")
        else:
            lines.append(f"diagnosis: detected at {d.detected_at:.1f} s; final ambiguity set "
                         f"{{{', '.join(d.candidates)}}}")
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
        d = self.diagnosis.result(1).as_dict()
        d["events"] = [{"t": e.t, "kind": e.kind, "text": e.text}
                       for _, e in self.diagnosis.events]
        return d

    def prognosis_dict(self) -> dict:
        out = []
        for p in self.prognosis.predictions:
            lo, hi = p.eol_bounds
            out.append({"t_p": p.t_p, "eol_mean": p.eol_mean, "eol_lower": lo, "eol_upper": hi,
                        "rul_mean": p.rul_mean, "crossing_fraction": p.crossing_fraction})
        return {"predictions": out, "skipped": self.prognosis.skipped,
                "failed": self.prognosis.failed,
                "onset_time": self.prognosis.prognoser.onset_time}
