"""The diagnoser on the emulated stand in lockstep: every fault kind detected and isolated on
a scenario of its own, nominal runs quiet, and a campaign on Dask equal to the process pool.

The scenarios run in a process pool of two (the machine's cores), through the same
``hil.campaigns.diagnosis.run_scenario`` the campaigns use: the emulated stand, the drivers and the
online diagnoser(s).
"""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor

import pytest

from hil.campaigns.diagnosis import Spec, make_mix, run_campaign, run_scenario, score

BOTH = (1, 2)

#: (diagnosis fault kind, shape, load lb, plant fault entry or None, models)
CASES = [
    ("nominal", "sine", 30.0, None, BOTH),
    ("nominal", "trapezoid", -50.0, None, BOTH),
    ("position_sensor_failure", "sine", 20.0,
     {"kind": "dead", "sensor": "encoder_faulty"}, BOTH),
    ("jam", "sine", 40.0, {"kind": "jam", "actuator": "faulty", "magnitude": 0.25}, (1,)),
    ("spall", "triangle", -30.0, {"kind": "spall", "actuator": "faulty", "magnitude": 2.5},
     (1,)),
    ("motor_failure", "sine", 0.0, {"kind": "motor_failure", "actuator": "faulty"}, (1,)),
    ("current_sensor_bias", "sine", -40.0,
     {"kind": "bias", "sensor": "current_faulty", "magnitude": 0.35}, (1,)),
    ("current_sensor_drift", "triangle", 30.0,
     {"kind": "drift", "sensor": "current_faulty", "magnitude": -0.04}, (1,)),
    ("current_sensor_scaling", "sine", 50.0,
     {"kind": "scaling", "sensor": "current_faulty", "magnitude": 0.3}, (1,)),
    ("current_sensor_stuck", "sweep", 20.0, {"kind": "stuck", "sensor": "current_faulty"}, (1,)),
    ("temperature_sensor_bias", "sine", 30.0,
     {"kind": "bias", "sensor": "tc_housing_faulty", "magnitude": 2.5}, BOTH),
    ("temperature_sensor_drift", "trapezoid", -20.0,
     {"kind": "drift", "sensor": "tc_housing_faulty", "magnitude": 0.12}, BOTH),
    ("temperature_sensor_scaling", "sine", 0.0,
     {"kind": "scaling", "sensor": "tc_housing_faulty", "magnitude": 0.1}, (1,)),
    ("temperature_sensor_stuck", "sine", 40.0, {"kind": "stuck", "sensor": "tc_housing_faulty"},
     BOTH),
    ("position_sensor_stuck", "sine", 30.0, {"kind": "stuck", "sensor": "encoder_faulty"}, (2,)),
    ("current_sensor_failure", "sine", 30.0, {"kind": "dead", "sensor": "current_faulty"}, (1,)),
    ("temperature_sensor_failure", "sine", 30.0,
     {"kind": "dead", "sensor": "tc_housing_faulty"}, BOTH),
]
ONSET = 10.0
#: Faults the residuals and the features cannot tell apart on a short run (see the tables):
#: the true fault must be in the final set, and the set no larger than this.
AMBIGUOUS = {"temperature_sensor_bias": 2, "temperature_sensor_scaling": 2,
             "temperature_sensor_drift": 2, "jam": 2,
             "current_sensor_scaling": 2, "current_sensor_bias": 2, "current_sensor_drift": 2,
             "motor_failure": 4}


def _spec(k: int, case) -> Spec:
    kind, shape, load, entry, models = case
    fault = None if entry is None else {**entry, "onset": ONSET}
    return Spec(k, kind, shape, load, 0.035, ONSET, 500 + k, fault, models, duration=26.0)


#: A fault neither model's tables know, run beside the cases: the load cell reads zero.
DEAD_LOAD_CELL = Spec(len(CASES), "nominal", "sine", 30.0, 0.035, ONSET, 500 + len(CASES),
                      {"kind": "dead", "sensor": "load_cell", "onset": ONSET}, BOTH,
                      duration=26.0)


@pytest.fixture(scope="module")
def results():
    specs = [*(_spec(k, c) for k, c in enumerate(CASES)), DEAD_LOAD_CELL]
    with ProcessPoolExecutor(2) as ex:
        return list(ex.map(run_scenario, specs))



@pytest.mark.timeout(600)
@pytest.mark.parametrize("k", range(len(CASES)), ids=[f"{c[0]}-{c[1]}" for c in CASES])
def test_fault_is_detected_and_isolated(results, k):
    r = results[k]
    kind, _, _, entry, models = CASES[k]
    for m in models:
        d = r[f"model{m}"]
        if entry is None:
            assert d["detected_at"] is None, (m, d)
            continue
        truth = kind
        # a dead sensor reads zero (D); a stuck one holds its last reading (Z only)
        assert bool(d["dead"]) == kind.endswith("_sensor_failure"), (m, d)
        assert d["detected_at"] is not None and d["detected_at"] >= ONSET, (m, d)
        assert truth in d["candidates"], (m, d)
        assert len(d["candidates"]) <= (AMBIGUOUS.get(truth, 1) if m == 1 else 1), (m, d)


@pytest.mark.timeout(600)
def test_model_2_takes_the_load_from_the_load_actuators_current(results):
    """The paper's eq. 6: Model 2's load on the screw is the load motor's current, so a dead
    load cell leaves it quiet, while Model 1, which takes the load from the cell, sees the
    test motor draw a current the cell's zero load does not explain."""
    r = results[len(CASES)]
    assert r["model2"]["detected_at"] is None, r["model2"]
    assert r["model1"]["detected_at"] is not None and r["model1"]["detected_at"] >= ONSET


@pytest.mark.timeout(600)
def test_dask_local_cluster_gives_the_process_pool_result():
    distributed = pytest.importorskip("distributed")
    specs = make_mix(2, seed=3, counts={"position_sensor_stuck": 1, "temperature_sensor_bias": 1,
                                        "temperature_sensor_drift": 0,
                                        "temperature_sensor_stuck": 1})
    specs = [Spec(**{**s.__dict__, "duration": 22.0}) for s in specs]
    with ProcessPoolExecutor(2) as ex:
        local = run_campaign(specs, ex)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        remote = run_campaign(specs, client.get_executor())
    strip = [{k: v for k, v in r.items() if k != "wall"} for r in local]
    assert strip == [{k: v for k, v in r.items() if k != "wall"} for r in remote]
    assert score(local, 2) == score(remote, 2)


def test_diagnosis_is_the_same_however_the_blocks_are_chunked(tmp_path) -> None:
    """Live, the diagnoser gets the drivers' blocks (10 ms of Galil data record each);
    offline, a recording is joined into 0.5 s or 2 s blocks first. Every difference is a
    central one and every window ends on the 0.5 s hop, so the events are identical."""
    from hil.online.diagnoser import nominal_model, stand_wiring
    from hil.records.recording import Recorder
    from hil.scenario.config import scenario_from_dict
    from hil.stand.assembly import assemble
    from hil.stand.runner import StandRun
    from reasoning.diagnosis.diagnoser import diagnose

    sc = scenario_from_dict({
        "name": "chunks", "seed": 41,
        "profile": {"shape": "sine", "motion": 0.0, "load": 150.0, "duration": 24.0},
        "safety": {"current_limit": 15.0},
        "fault": [{"kind": "jam", "actuator": "faulty", "onset": 10.0, "magnitude": 0.25}]})
    bench = assemble(sc, None)
    recorder = Recorder(tmp_path / "chunks.tdms", {"scenario": sc.name})
    run = StandRun(sc, bench, recorder)
    run.keep_blocks = True
    try:
        run.run()
    finally:
        bench.close()
        recorder.close()
    blocks = [b for bs in run.blocks.values() for b in bs]
    wiring = stand_wiring(sc.stand, "faulty")
    seen = {}
    for chunk in (0.0, 0.5, 2.0):
        result, events = diagnose(blocks, nominal_model(), 1, wiring, chunk=chunk)
        seen[chunk] = [(round(e.t, 6), e.kind, e.text) for e in events]
        assert result.detected_at is not None and result.detected_at >= 9.0
        assert "jam" in result.candidates
    assert seen[0.0] == seen[0.5] == seen[2.0]
