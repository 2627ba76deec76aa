"""The prognoser rides along a run without ever holding up its control loop.

Each prediction here is made to wait on an event that is set only after the run has
returned: if the loop waited for a prediction, the run could not finish. Then the queue is
released and every scheduled prediction arrives, in stand-time order.
"""

from __future__ import annotations

import threading

import pytest

from hil.online.prognoser import OnlinePrognosis, Schedule
from hil.scenario.config import scenario_from_dict
from hil.stand.assembly import assemble
from hil.stand.runner import StandRun
from reasoning.prognosis import PrognosisConfig


def _run(speed, seconds):
    sc = scenario_from_dict({"name": "prog", "seed": 4,
                             "profile": {"shape": "sine", "motion": 0.0, "load": 100.0,
                                         "duration": seconds}})
    online = OnlinePrognosis("tc_housing_faulty",
                             PrognosisConfig(onset=20.0, q=8, k=30, iterations=2),
                             Schedule(interval=1.0, keep_all=speed is None))
    online.confirm("jam", 0.0)
    gate = threading.Event()
    started = threading.Event()
    predict = online.prognoser.predict

    def held(t_p, history=None):
        started.set()
        gate.wait(60.0)
        return predict(t_p, history)

    online.prognoser.predict = held
    bench = assemble(sc, speed)
    run = StandRun(sc, bench, None)
    run.on_block = online
    try:
        result = run.run()
    finally:
        bench.close()
    # a prediction was under way during the run (its thread may be scheduled only now, on
    # a loaded machine: what matters is that the run did not wait for it)...
    assert started.wait(30.0)
    waiting = [f for f in online._pending if not f.done()]
    assert waiting  # ...and still is: the loop went on without it
    assert result.end == "complete", result.reason
    gate.set()
    return online, online.finish(), result


@pytest.mark.timeout(300)
def test_lockstep_loop_never_waits_for_a_prediction():
    online, preds, result = _run(None, 6.0)
    assert result.samples["daq_low"] == 6000  # every cycle of the loop ran
    # in lockstep every scheduled prediction is kept: one a second from the onset
    assert len(preds) >= 4 and online.skipped == 0
    assert [p.t_p for p in preds] == sorted(p.t_p for p in preds)


@pytest.mark.timeout(300)
def test_real_time_loop_never_waits_for_a_prediction():
    online, preds, result = _run(1.0, 5.0)
    # in real time a prediction due while one is in progress is skipped, not queued
    assert online.skipped >= 1 and len(preds) >= 1
    assert result.loop_jitter_ms and result.samples.get("daq_low", 0) > 3000


def test_a_failed_prediction_costs_that_prediction_not_the_run():
    import numpy as np

    from drivers.streams import SampleBlock

    online = OnlinePrognosis("tc", PrognosisConfig(onset=20.0), Schedule(interval=1.0))
    online.confirm("jam", 0.0)

    def broken(t_p, history=None):
        raise np.linalg.LinAlgError("Matrix is not positive definite")

    online.prognoser.predict = broken
    for k in range(300):  # 3 s of 10 ms blocks
        online(SampleBlock("daq_low", k * 0.01, 1000.0, ("tc",), ("degC",),
                           np.full((10, 1), 30.0 + k * 0.01)))
    assert online.finish() == [] and online.failed >= 2


def test_a_prediction_that_finishes_while_being_collected_is_kept() -> None:
    """A real future that completes between the collector's look at it and the next: it
    must end up published or still pending, never in neither."""
    from concurrent.futures import Future

    import numpy as np

    from reasoning.prognosis.prognoser import Prediction

    class Racing(Future):
        """Not done when first asked, done from the second time on (the race, made
        certain)."""

        def __init__(self, value) -> None:
            super().__init__()
            self._asked = 0
            self._value = value

        def done(self) -> bool:
            self._asked += 1
            if self._asked == 2:
                self.set_result(self._value)
            return super().done()

    online = OnlinePrognosis("tc", PrognosisConfig(onset=20.0), Schedule(interval=1.0))
    p = Prediction(5.0, np.array([10.0]), np.array([5.0, 6.0]), np.zeros(2), np.zeros((2, 2)))
    online._pending.append(Racing(p))
    online._collect()
    online._collect()
    assert online.predictions == [p]
    online._worker.shutdown()
