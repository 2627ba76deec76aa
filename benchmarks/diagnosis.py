"""Offline diagnoser throughput on a recorded full-suite stream, and a campaign's wall time.

Part 1 records 60 s of the emulated stand (every stream: the Galil data record at 512 Hz,
the 1 kHz and 20 kHz cards, the setpoints; a spall injected at 20 s so the lazy features
run too) to TDMS, reads it back, and times Model 1 and Model 2 over the blocks in time
order, once as recorded and once joined into 2 s blocks (``hil diagnose``): the
real-time factor is stand seconds per wall second of diagnosis alone (the read is timed
apart). Part 2 runs a Model 1 campaign on the local process pool (``--scale 1`` is the full
320 scenarios) and reports its wall time. Prints a table and, last, one JSON line.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path


def record(path: Path) -> float:
    """Record a run to diagnose offline; returns its duration in stand seconds."""
    from hil.records.recording import Recorder
    from hil.scenario.config import scenario_from_dict
    from hil.stand.assembly import assemble
    from hil.stand.runner import StandRun

    sc = scenario_from_dict({
        "name": "bench", "seed": 9, "profile": {"shape": "sine", "motion": 0.0,
                                                "load": 150.0, "duration": 60.0},
        "safety": {"current_limit": 15.0},
        "fault": [{"kind": "spall", "actuator": "faulty", "onset": 20.0, "magnitude": 2.0}]})
    bench = assemble(sc, None)
    rec = Recorder(path, {"scenario": "bench", "stand": sc.stand.as_dict(), "actuator": "faulty"})
    try:
        StandRun(sc, bench, rec).run()
    finally:
        bench.close()
        rec.close()
    return sc.profile.duration


def throughput(path: Path, duration: float) -> dict:
    """Offline diagnosis of the recording at ``path``, both models, as recorded and chunked."""
    from hil.online.diagnoser import nominal_model, stand_wiring
    from hil.records.offline import recording_context
    from reasoning.diagnosis.diagnoser import diagnose

    t0 = time.perf_counter()
    blocks, stand, actuator, _ = recording_context(path)
    read = time.perf_counter() - t0
    out = {"read_seconds": read, "blocks": len(blocks)}
    model = nominal_model()
    for m in (1, 2):
        # as recorded (the live run's blocks) and joined into 2 s blocks, as
        # ``hil diagnose`` runs; the events are the same either way
        for name, chunk in (("as_recorded", 0.0), ("chunked", 2.0)):
            t0 = time.perf_counter()
            result, _ = diagnose(blocks, model, m, stand_wiring(stand, actuator), chunk=chunk)
            wall = time.perf_counter() - t0
            out[f"model{m}_{name}_rtf"] = duration / wall
        out[f"model{m}_final"] = result.candidates
    return out


def campaign(scale: float, workers: int) -> dict:
    """A Table 5 campaign at ``scale`` on ``workers`` processes: its wall time and accuracy."""
    from hil.campaigns import diagnosis as c

    specs = c.make_mix(1, seed=77, scale=scale)
    t0 = time.perf_counter()
    with ProcessPoolExecutor(workers) as ex:
        results = c.run_campaign(specs, ex)
    wall = time.perf_counter() - t0
    s = c.score(results, 1)
    return {"campaign_scenarios": len(specs), "campaign_wall_seconds": wall,
            "campaign_accuracy": s["accuracy"], "campaign_seconds_per_scenario": wall / len(specs)}


def main() -> None:
    """Diagnosis throughput and campaign rate; print the figures and one JSON line."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--scale", type=float, default=1.0, help="campaign size (1 = 320 scenarios)")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.tdms"
        duration = record(path)
        result = throughput(path, duration)
    print(f"offline diagnosis of {duration:.0f} s of the full suite ({result['blocks']} blocks, "
          f"read in {result['read_seconds']:.2f} s), real-time factor as recorded / in 2 s "
          f"blocks: Model 1 {result['model1_as_recorded_rtf']:.0f}× / "
          f"{result['model1_chunked_rtf']:.0f}×, Model 2 {result['model2_as_recorded_rtf']:.0f}× / "
          f"{result['model2_chunked_rtf']:.0f}× (target ≥ 200×)")
    if args.scale > 0:
        result.update(campaign(args.scale, args.workers))
        print(f"Model 1 campaign: {result['campaign_scenarios']} scenarios in "
              f"{result['campaign_wall_seconds']:.0f} s on {args.workers} workers "
              f"({result['campaign_seconds_per_scenario']:.2f} s each; target 320 in ≤ 600 s)")
    print(json.dumps({"benchmark": "diagnosis", **result}, default=str))


if __name__ == "__main__":
    main()
