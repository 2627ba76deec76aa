"""The diagnoser inside the bridge.

Wiring from the stand's configuration, the shipped nominal model, and an online hook that shows and
records every diagnosis event.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from drivers.streams import SampleBlock, coalesce
from hil.scenario.stand import StandConfig
from reasoning.diagnosis.diagnoser import SATURATION_CURRENT, Diagnoser, DiagnosisEvent
from reasoning.diagnosis.frames import Wiring, wiring_for
from reasoning.diagnosis.models import NominalModel

#: The FLEA stand's nominal model, fitted by ``hil campaign fit`` on nominal runs
#: of the emulated stand (seeds the campaigns do not use).
NOMINAL_MODEL = "flea_nominal_model.json"


def model_name(environment: str = "clean") -> str:
    """The shipped model's file for a stand in ``environment``.

    A stand that shakes and hums is fitted on its own nominal runs, as a real stand is (``hil
    campaign fit --environment``).
    """
    if environment in ("", "clean"):
        return NOMINAL_MODEL
    return f"flea_nominal_model_{Path(environment).stem}.json"


def nominal_model(path: str | Path | None = None, environment: str = "clean") -> NominalModel:
    """The model at ``path``, or the shipped one for the stand's ``environment``."""
    if path is not None:
        return NominalModel.load(path)
    ref = resources.files("hil").joinpath(f"data/{model_name(environment)}")
    if not ref.is_file():
        raise FileNotFoundError(f"no nominal model is shipped for the {environment!r} "
                                f"environment: fit one with `hil campaign fit --environment "
                                f"{environment} --out DIR` and give it as --nominal-model")
    return NominalModel.load(ref)


def stand_wiring(stand: StandConfig, actuator: str) -> Wiring:
    """The diagnoser's view of ``actuator`` on the stand a scenario describes."""
    scales = stand.scales
    return wiring_for(stand.axes.of(actuator), actuator, scales.counts_per_metre,
                      1.0 / scales.current_monitor_volts_per_amp,
                      1.0 / scales.load_cell_volts_per_newton,
                      1.0 / stand.daq.high.accelerometer_volts_per_g,
                      load_axis=stand.axes.of("load"))


def saturation_current(stand: StandConfig) -> float:
    """A, where the watched motor's current counts as saturated.

    90 % of the test axes' torque limit on a stand whose controller shares the supply (``[galil]
    torque_limit``), else the diagnoser's own default (90 % of the amplifiers' 10 A).
    """
    limit = stand.galil.torque_limit
    if limit is None:
        return SATURATION_CURRENT
    return 0.9 * limit.test


#: Stand seconds of blocks gathered before the diagnoser sees them. The diagnoser decides on
#: its 0.5 s window hops whatever the blocks' size (its events carry the stand time of the
#: window, not of the delivery), but its cost is mostly per block, so it is handed one
#: joined block per hop rather than the loop's 10 ms ones. An event reaches the status line
#: at most one hop later.
FEED_SPAN = 0.5


class OnlineDiagnosis:
    """Feeds a run's blocks to one diagnoser per model.

    Events go to the recorder and a callback (the status line).
    """

    def __init__(self, stand: StandConfig, actuator: str, models: tuple[int, ...] = (1,),
                 model: NominalModel | None = None, recorder=None, show=None,
                 span: float = FEED_SPAN) -> None:
        nominal = model or nominal_model(environment=stand.links.environment)
        wiring = stand_wiring(stand, actuator)
        self.diagnosers = {m: Diagnoser(nominal, m, wiring,
                                        saturation_current=saturation_current(stand))
                           for m in models}
        self.recorder = recorder
        self.show = show
        self.span = span
        self.events: list[tuple[int, DiagnosisEvent]] = []
        self._gathered: list[SampleBlock] = []
        self._due: float | None = None  # stand time of the next hand-over

    def __call__(self, block: SampleBlock) -> None:
        """Take a block; diagnose what has gathered once a span of it is in."""
        self._gathered.append(block)
        t = block.t_last
        if self._due is None:
            self._due = t + self.span
        if t >= self._due:
            self._due = t + self.span
            self._hand_over()

    def _hand_over(self) -> None:
        gathered, self._gathered = self._gathered, []
        for block in coalesce(gathered, self.span) if self.span > 0 else gathered:
            for m, d in self.diagnosers.items():
                self._emit(m, d.add(block))

    def finish(self, cut_short: bool = False) -> None:
        """Diagnose what is left, and each model's end (``cut_short``: the run was tripped)."""
        self._hand_over()
        for m, d in self.diagnosers.items():
            self._emit(m, d.finish(cut_short))

    def _emit(self, m: int, events: list[DiagnosisEvent]) -> None:
        for e in events:
            self.events.append((m, e))
            if self.recorder is not None:
                self.recorder.event(e.t, f"diagnosis.model{m}.{e.kind}", e.text,
                                    tuple(e.candidates))
            if self.show is not None:
                self.show(m, e)

    def result(self, m: int = 1):
        """Model ``m``'s diagnosis so far."""
        return self.diagnosers[m].result
