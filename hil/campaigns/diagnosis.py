"""Diagnosis campaigns: the paper's Table 5 and Table 7 mixes, run on an executor.

Each scenario is 30 s of one profile shape (sine, trapezoid, triangle, sine sweep) under a
constant load between −70 and +70 lb on the faulty actuator, with one fault injected
part-way (or none). Scenarios run on the emulated stand in lockstep, through the same
drivers and the same online diagnoser as ``hil run``, one per worker process: a local process
pool by default, a Dask cluster when given a scheduler address. A diagnosis is correct when
the true fault is in the final ambiguity set (the paper's rule); the singleton-only rate is
reported beside it.

``hil campaign fit`` runs the nominal training set (its own seeds) and writes a nominal
model; the shipped one is its output with the defaults.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from concurrent.futures import Executor, as_completed
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from hil.campaigns.pool import campaign_pool

LB = 4.4482216
SHAPES = ("sine", "trapezoid", "triangle", "sweep")
DURATION = 30.0
#: Table 5 (Model 1) and Table 7 (Model 2) mixes: fault kind → scenarios.
MIX = {
    1: {"nominal": 134, "position_sensor_failure": 21, "jam": 15, "spall": 15,
        "motor_failure": 15, "current_sensor_bias": 15, "current_sensor_drift": 15,
        "current_sensor_scaling": 15, "current_sensor_stuck": 15,
        "temperature_sensor_bias": 15, "temperature_sensor_drift": 15,
        "temperature_sensor_scaling": 15, "temperature_sensor_stuck": 15},
    2: {"position_sensor_stuck": 20, "temperature_sensor_bias": 60,
        "temperature_sensor_drift": 60, "temperature_sensor_stuck": 60},
}
#: Seeds of the nominal training runs; campaigns draw theirs from 1000 up.
FIT_SEEDS = range(100, 142)


def fault_entry(kind: str, onset: float, rng: np.random.Generator) -> dict | None:
    """The plant's fault entry for one diagnosis fault kind, with a random magnitude.

    Magnitudes are incipient, not catastrophic: a jam adding 0.15–1 A of friction current,
    a current-sensor bias of 0.2–0.5 A, a thermocouple bias of 1–4 K, drifts that take
    10–30 s to reach those sizes.
    """
    sign = 1.0 if rng.random() < 0.5 else -1.0
    act = {"actuator": "faulty", "onset": onset}
    if kind == "nominal":
        return None
    if kind in ("position_sensor_failure",):
        return {"kind": "dead", "sensor": "encoder_faulty", "onset": onset}
    if kind == "position_sensor_stuck":
        return {"kind": "stuck", "sensor": "encoder_faulty", "onset": onset}
    if kind == "jam":
        return {"kind": "jam", **act, "magnitude": float(rng.uniform(0.1, 0.3))}
    if kind == "spall":
        return {"kind": "spall", **act, "magnitude": float(rng.uniform(1.0, 3.0))}
    if kind == "motor_failure":
        return {"kind": "motor_failure", **act}
    sensor, _, what = kind.partition("_sensor_")
    name = {"current": "current_faulty", "temperature": "tc_housing_faulty"}[sensor]
    ranges = {("current", "bias"): (0.2, 0.5), ("current", "drift"): (0.015, 0.05),
              ("current", "scaling"): (0.15, 0.4), ("temperature", "bias"): (1.0, 4.0),
              ("temperature", "drift"): (0.05, 0.2), ("temperature", "scaling"): (0.05, 0.15)}
    if what == "stuck":
        return {"kind": "stuck", "sensor": name, "onset": onset}
    lo, hi = ranges[(sensor, what)]
    return {"kind": what, "sensor": name, "onset": onset,
            "magnitude": sign * float(rng.uniform(lo, hi))}


@dataclass(frozen=True)
class Spec:
    """One campaign scenario."""

    index: int
    fault: str  # the diagnosis fault kind ("nominal" for none)
    shape: str
    load_lb: float
    amplitude: float
    onset: float
    seed: int
    entry: dict | None
    models: tuple[int, ...] = (1,)
    duration: float = DURATION
    flight: str = ""  # shape "flight": a log to replay; "" for the synthetic flight of seed
    start: float = 0.0  # s into the log where the flight's segment starts
    environment: str = "clean"  # the emulated stand's surroundings (stand.links.environment)


def make_mix(model: int, seed: int = 1, counts: dict[str, int] | None = None,
             scale: float = 1.0, flights: list[str] | None = None,
             environment: str = "clean") -> list[Spec]:
    """The campaign's scenarios; ``scale`` shrinks every count (at least one each).

    ``flights`` makes it a flight campaign: each scenario replays a flight instead of a lab
    shape — ``[("", 0.0)]`` the synthetic flights of the scenarios' seeds (60 s each), or
    segments of logs (:func:`flight_segments`), taken in turn — with the same faults at the
    same kind of onsets.
    """
    rng = np.random.default_rng(seed)
    mix = counts or MIX[model]
    specs = []
    for kind, n in mix.items():
        for _ in range(max(1, round(n * scale)) if n else 0):
            k = len(specs)
            onset = float(rng.uniform(8.0, 16.0))
            load, amplitude = float(np.round(rng.uniform(-70, 70), 1)), float(
                rng.uniform(0.025, 0.04))
            entry = fault_entry(kind, onset, rng)
            if flights:
                path, start = flights[k % len(flights)]
                specs.append(Spec(k, kind, "flight", 0.0, 0.0, onset, 1000 + seed * 10000 + k,
                                  entry, (model,), FLIGHT_SECONDS, path, start, environment))
            else:
                specs.append(Spec(k, kind, SHAPES[k % len(SHAPES)], load, amplitude, onset,
                                  1000 + seed * 10000 + k, entry, (model,),
                                  environment=environment))
    return specs


#: Seconds of a synthetic flight in the nominal training set and the flight campaigns.
FLIGHT_SECONDS = 60.0


def flight_segments(paths: list[str], seconds: float = FLIGHT_SECONDS
                    ) -> tuple[list[tuple[str, float]], list[str]]:
    """Each log cut into whole ``seconds``-long segments.

    A shorter log is one segment; one line for each log that cannot be read.
    """
    from drivers.mavlink import MavlinkSourceError, read_log

    segments, problems = [], []
    for path in paths:
        try:
            log = read_log(path)
        except MavlinkSourceError as exc:
            problems.append(str(exc))
            continue
        if log.state is None:
            problems.append(f"{path}: no servo outputs in the log")
            continue
        span = float(log.state.times()[-1] - log.state.times()[0])
        segments += [(path, k * seconds) for k in range(max(1, int(span // seconds)))]
    return segments, problems


def _segment(log, start: float, seconds: float):
    """``log`` cut to the ``seconds`` of its flight from ``start``.

    Vehicle time from its first state sample.
    """
    from dataclasses import replace

    t = log.state.times()
    keep = (t >= t[0] + start) & (t < t[0] + start + seconds)
    state = replace(log.state, t0=float(t[keep][0]), data=log.state.data[keep],
                    timestamps=t[keep])
    return replace(log, state=state)


def flight_of(spec: Spec):
    """The flight of ``spec``: its segment of a log, or the synthetic flight of its seed.

    The synthetic one through ``hil.flight.replay.read_flight``: written as a tlog, read back as a
    user's log is.
    """
    from drivers.mavlink import read_log
    from hil.flight.replay import flight_scenario, read_flight

    if spec.flight:
        log = _segment(read_log(spec.flight), spec.start, spec.duration)
    else:
        log, _ = read_flight(f"synthetic:{spec.seed}:{spec.duration:g}")
    sc, _ = flight_scenario(log, f"{spec.fault}-{spec.index}", seed=spec.seed)
    return sc


def scenario_of(spec: Spec):
    """The scenario a campaign spec runs: a profile or a flight, its fault and its stand."""
    from hil.scenario.config import SafetyLimits, scenario_from_dict

    if spec.shape == "flight":
        sc = flight_of(spec)
        sc.faults = [spec.entry] if spec.entry else []
        sc.safety = SafetyLimits(temperature_abort=60.0)
        stand = sc.stand.with_environment(spec.environment)
        sc.stand = replace(stand, galil=replace(stand.galil, data_record_samples=8))
        return _watched_accelerometer_only(sc)
    data = {"name": f"{spec.fault}-{spec.index}", "seed": spec.seed, "actuator": "faulty",
            "profile": {"shape": spec.shape, "amplitude": spec.amplitude, "frequency": 0.25,
                        "frequency_end": 0.5, "sweep_period": 20.0, "motion": 0.0,
                        "load": spec.load_lb * LB, "duration": spec.duration},
            # the paper's 6 A supply limit, as every run: the controller's torque limits
            # keep a jammed or failed motor within it
            "fault": [spec.entry] if spec.entry else [],
            "stand": {"galil": {"data_record_samples": 8},
                      "links": {"environment": spec.environment}}}
    return _watched_accelerometer_only(scenario_from_dict(data, f"<campaign {spec.index}>"))


def _watched_accelerometer_only(sc):
    # the 20 kHz card samples only the watched actuator's nut: the other accelerometer is
    # read by nothing in a campaign, and it was half of the card's 1 600 CAN frames a second
    daq = sc.stand.daq
    watched = f"accel_{sc.actuator}"
    high = replace(daq.high, accelerometers={watched: daq.high.accelerometers[watched]})
    sc.stand = replace(sc.stand, daq=replace(daq, high=high))
    return sc


def run_scenario(spec: Spec, model_path: str | None = None, collect: bool = False) -> dict:
    """Run one scenario with the online diagnoser(s); a plain dict comes back (picklable)."""
    from hil.online.diagnoser import OnlineDiagnosis, nominal_model
    from hil.stand.assembly import assemble
    from hil.stand.runner import StandRun
    from reasoning.diagnosis.fit import frames_of

    sc = scenario_of(spec)
    # Not pinned to one core: a campaign already keeps every core busy with a stand per
    # worker, and pinning each to one core only made them queue for it.
    bench = assemble(sc, None, one_core=False)
    try:
        run = StandRun(sc, bench, None)
        online = None
        if not collect:
            online = OnlineDiagnosis(sc.stand, sc.actuator, spec.models,
                                     nominal_model(model_path, spec.environment))
            run.on_block = online
        else:
            run.keep_blocks = True
        result = run.run()
    finally:
        bench.close()
    out = {"spec": dataclasses.asdict(spec), "end": result.end, "reason": result.reason,
           "wall": result.wall_seconds}
    if collect:
        from hil.online.diagnoser import stand_wiring

        blocks = [b for v in run.blocks.values() for b in v]
        out["run"] = frames_of(blocks, stand_wiring(sc.stand, sc.actuator))
        return out
    online.finish(cut_short=result.end != "complete")
    for m in spec.models:
        d = online.result(m)
        out[f"model{m}"] = {"detected_at": d.detected_at, "candidates": list(d.candidates),
                            "features": d.features, "magnitudes": d.magnitudes,
                            "slopes": d.slopes, "stuck": d.stuck, "dead": d.dead,
                            "isolated_at": d.isolated_at}
    return out


def executor_for(scheduler: str | None, workers: int | None) -> Executor:
    """A local process pool, or a Dask cluster's ``concurrent.futures`` executor."""
    if scheduler:
        try:
            from distributed import Client
        except ImportError:
            raise RuntimeError("a Dask scheduler needs the 'distributed' package: "
                               "pip install 'flea-hil-bridge[campaign]'") from None
        return Client(scheduler).get_executor()
    return campaign_pool(workers)


def run_campaign(specs: list[Spec], executor: Executor, model_path: str | None = None,
                 progress: Callable[[int, int], None] | None = None) -> list[dict]:
    """Run ``specs`` on ``executor``; a spec whose run fails is scored as an error, not lost."""
    futures = {executor.submit(run_scenario, s, model_path): s.index for s in specs}
    results: list[dict] = []
    for k, fut in enumerate(as_completed(futures), 1):
        try:
            results.append(fut.result())
        except Exception as exc:  # one broken scenario is a result, not the campaign's end
            spec = next(s for s in specs if s.index == futures[fut])
            results.append({"spec": dataclasses.asdict(spec), "end": "error",
                            "reason": f"{type(exc).__name__}: {exc}"})
        if progress:
            progress(k, len(specs))
    return sorted(results, key=lambda r: r["spec"]["index"])


# -- scoring -----------------------------------------------------------------------------------


def score(results: list[dict], model: int) -> dict:
    """The paper's table (scenarios, correct, %) per fault, and the campaign's other figures."""
    rows: dict[str, dict] = {}
    confusion: dict[str, dict[str, float]] = {}
    det_delays, iso_delays = [], []
    false_alarms = nominal_runs = missed = faulty_runs = 0
    for r in results:
        truth = r["spec"]["fault"]
        row = rows.setdefault(truth, {"scenarios": 0, "correct": 0, "singleton": 0,
                                      "detected": 0})
        row["scenarios"] += 1
        d = r.get(f"model{model}")
        if d is None:
            continue
        cands = d["candidates"]
        detected = d["detected_at"] is not None
        onset = r["spec"]["onset"]
        if truth == "nominal":
            nominal_runs += 1
            false_alarms += detected
            ok = not detected
            single = ok
            label = "nominal" if not detected else (cands[0] if len(cands) == 1 else "ambiguous")
        else:
            faulty_runs += 1
            missed += not detected
            ok = detected and truth in cands and d["detected_at"] >= onset - 1.0
            single = ok and len(cands) == 1
            label = ("missed" if not detected else cands[0] if len(cands) == 1
                     else "ambiguous" if truth in cands else "wrong")
            if detected:
                det_delays.append(d["detected_at"] - onset)
                if d["isolated_at"] is not None:
                    iso_delays.append(d["isolated_at"] - onset)
        row["correct"] += ok
        row["singleton"] += single
        row["detected"] += detected
        confusion.setdefault(truth, {}).setdefault(label, 0)
        confusion[truth][label] += 1
    total = sum(r["scenarios"] for r in rows.values())
    correct = sum(r["correct"] for r in rows.values())
    single = sum(r["singleton"] for r in rows.values())
    for row in rows.values():
        row["accuracy"] = 100.0 * row["correct"] / row["scenarios"]
        row["singleton_accuracy"] = 100.0 * row["singleton"] / row["scenarios"]
    return {
        "model": model, "rows": rows, "scenarios": total, "correct": correct,
        "accuracy": 100.0 * correct / max(total, 1),
        "singleton_accuracy": 100.0 * single / max(total, 1),
        "false_alarm_rate": 100.0 * false_alarms / nominal_runs if nominal_runs else None,
        "missed_detections": missed, "faulty_runs": faulty_runs,
        "mean_detection_delay": float(np.mean(det_delays)) if det_delays else None,
        "mean_isolation_delay": float(np.mean(iso_delays)) if iso_delays else None,
        "confusion": confusion,
        "errors": [r["reason"] for r in results if r.get("end") == "error"],
    }


def table_text(s: dict) -> str:
    """A campaign's table as text, in the paper's Table 5/7 columns."""
    lines = [f"Model {s['model']}: {s['scenarios']} scenarios",
             f"{'fault':32s} {'scenarios':>9s} {'correct':>8s} {'% accuracy':>10s} "
             f"{'% singleton':>11s}"]
    for fault, r in s["rows"].items():
        lines.append(f"{fault:32s} {r['scenarios']:9d} {r['correct']:8d} {r['accuracy']:10.2f} "
                     f"{r['singleton_accuracy']:11.2f}")
    lines.append(f"{'overall':32s} {s['scenarios']:9d} {s['correct']:8d} {s['accuracy']:10.2f} "
                 f"{s['singleton_accuracy']:11.2f}")
    fa = s["false_alarm_rate"]
    lines.append("false alarms on nominal runs: " + ("n/a" if fa is None else f"{fa:.2f} %"))
    lines.append(f"missed detections: {s['missed_detections']} of {s['faulty_runs']}")
    for key, name in (("mean_detection_delay", "detection"), ("mean_isolation_delay",
                                                              "isolation")):
        v = s[key]
        lines.append(f"mean {name} delay: " + ("n/a" if v is None else f"{v:.2f} s"))
    if s["errors"]:
        lines.append(f"scenarios that failed to run: {len(s['errors'])}: {s['errors'][:3]}")
    return "\n".join(lines)


def write_outputs(s: dict, out_dir: Path, stem: str) -> dict[str, str]:
    """The campaign's CSV, PNG and JSON in ``out_dir``; returns their paths."""
    import csv

    out_dir.mkdir(parents=True, exist_ok=True)
    paths = {"csv": str(out_dir / f"{stem}.csv"), "png": str(out_dir / f"{stem}.png"),
             "text": str(out_dir / f"{stem}.txt")}
    with open(paths["csv"], "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["fault", "scenarios", "correct", "accuracy_percent",
                    "singleton_accuracy_percent"])
        for fault, r in s["rows"].items():
            w.writerow([fault, r["scenarios"], r["correct"], f"{r['accuracy']:.2f}",
                        f"{r['singleton_accuracy']:.2f}"])
        w.writerow(["overall", s["scenarios"], s["correct"], f"{s['accuracy']:.2f}",
                    f"{s['singleton_accuracy']:.2f}"])
    Path(paths["text"]).write_text(table_text(s) + "\n")
    _confusion_png(s, paths["png"])
    return paths


def _confusion_png(s: dict, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    truths = list(s["rows"])
    labels = sorted({lab for row in s["confusion"].values() for lab in row},
                    key=lambda x: (x not in truths, truths.index(x) if x in truths else 0, x))
    m = np.array([[s["confusion"].get(t, {}).get(lab, 0) for lab in labels] for t in truths])
    fig, ax = plt.subplots(figsize=(1.0 + 0.6 * len(labels), 1.0 + 0.45 * len(truths)))
    ax.imshow(m, cmap="Blues")
    for i in range(len(truths)):
        for j in range(len(labels)):
            if m[i, j]:
                ax.text(j, i, str(m[i, j]), ha="center", va="center", fontsize=7)
    ax.set_xticks(range(len(labels)), labels, rotation=60, ha="right", fontsize=7)
    ax.set_yticks(range(len(truths)), truths, fontsize=7)
    ax.set_xlabel("final diagnosis (singleton, 'ambiguous' = true fault in a larger set)")
    ax.set_title(f"Model {s['model']}: {s['accuracy']:.1f} % correct, "
                 f"{s['singleton_accuracy']:.1f} % singleton")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# -- the nominal training set -------------------------------------------------------------------


#: Seeds of the synthetic flights in the nominal training set; flight campaigns and the
#: false-alarm checks draw theirs from 5000 up.
FIT_FLIGHT_SEEDS = range(200, 216)


def nominal_specs(environment: str = "clean") -> list[Spec]:
    """The nominal training set: every shape, five loads, long runs and flights.

    Every shape under five loads, two long runs that heat the housing, and synthetic flights
    (manoeuvres, turbulence, regime changes, a varying load): the spread of every test must hold
    what the diagnoser will see in flight as well as in the lab.
    """
    specs = []
    loads = (-70.0, -35.0, 0.0, 35.0, 70.0)
    k = 0
    for shape in SHAPES:
        for load in loads:
            for amplitude in (0.025, 0.04):
                specs.append(Spec(k, "nominal", shape, load, amplitude, 0.0,
                                  FIT_SEEDS[k % len(FIT_SEEDS)], None,
                                  environment=environment))
                k += 1
    for load in (60.0, -60.0):
        specs.append(Spec(k, "nominal", "sine", load, 0.04, 0.0,
                          FIT_SEEDS[k % len(FIT_SEEDS)], None, duration=240.0,
                          environment=environment))
        k += 1
    for seed in FIT_FLIGHT_SEEDS:
        specs.append(Spec(k, "nominal", "flight", 0.0, 0.0, 0.0, seed, None,
                          duration=FLIGHT_SECONDS, environment=environment))
        k += 1
    return specs


def fit_nominal(executor: Executor, out: Path, scale: float = 1.0,
                environment: str = "clean") -> Path:
    """Run the nominal training set and fit a model to ``out``.

    Every ``1/scale``-th of the set; a stand in another ``environment`` is fitted on runs in it, as
    a real stand would be.
    """
    from reasoning.diagnosis.fit import NominalModelEstimator

    specs = nominal_specs(environment)
    if scale < 1.0:
        step = max(1, round(1.0 / max(scale, 1e-3)))
        specs = specs[::step]
    futures = [executor.submit(run_scenario, s, None, True) for s in specs]
    runs = [f.result()["run"] for f in futures]
    estimator = NominalModelEstimator().fit(
        runs, groups=["flight" if s.shape == "flight" else "lab" for s in specs],
        source=[f"{s.shape} {s.load_lb:+.0f} lb {s.duration:.0f} s seed {s.seed}" for s in specs])
    out.parent.mkdir(parents=True, exist_ok=True)
    estimator.save(out)
    return out
