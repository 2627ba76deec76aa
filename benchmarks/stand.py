"""The whole stand's speed: lockstep real-time factor with recording, and real-time jitter.

1. Lockstep: 30 s of the sine-under-load scenario on the emulated stand with every stream
   recorded to TDMS and the Galil data record at its full rate (DR every 2 samples), as a
   real-time factor (stand seconds per wall second).
2. Real time: 60 s of the same on the real-time clock, emulators in their own threads: the
   control loop's lateness against its 100 Hz schedule (p50, p99, max), the process's CPU use
   (both cores = 200 %) and DAQ frames lost.

The lockstep run is made twice, with the stand's threads on one core (as ``hil`` runs it)
and spread over the cores (the baseline), and a third time with the main parts timed: where
a stand second's wall time goes, against the 66.7 ms a 15× factor allows.

Prints a table and, last, one JSON line.
"""

from __future__ import annotations

import contextlib
import json
import os
import resource
import tempfile
import time
from collections import Counter
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path


def _scenario(duration: float):
    from hil.config import load_scenario

    sc = load_scenario("sine_60s")
    sc.profile = replace(sc.profile, duration=duration)
    return sc


def run(duration: float, speed: float | None, one_core: bool = True) -> dict:
    from hil.assembly import assemble
    from hil.recording import Recorder
    from hil.runner import StandRun

    sc = _scenario(duration)
    folder = Path(tempfile.mkdtemp(prefix="hil-bench-"))
    bench = assemble(sc, speed, one_core=one_core)
    recorder = Recorder(folder / "bench.tdms", {"scenario": sc.name})
    run = StandRun(sc, bench, recorder)
    cpu0 = resource.getrusage(resource.RUSAGE_SELF)
    t0 = time.perf_counter()
    try:
        result = run.run()
    finally:
        bench.close()
        recorder.close()
    wall = time.perf_counter() - t0
    cpu1 = resource.getrusage(resource.RUSAGE_SELF)
    cpu = (cpu1.ru_utime - cpu0.ru_utime) + (cpu1.ru_stime - cpu0.ru_stime)
    size = os.path.getsize(folder / "bench.tdms")
    gaps = sum(t.in_stream.gaps for t in run.tasks)
    return {"end": result.end, "stand_seconds": result.t_end, "wall_seconds": wall,
            "real_time_factor": result.t_end / wall, "cpu_percent": 100 * cpu / wall,
            "jitter_ms": result.loop_jitter_ms, "recording_mb": size / 1e6, "gaps": gaps}


@contextlib.contextmanager
def _timed(parts: dict[str, tuple[type, str]]) -> Iterator[Counter]:
    """Accumulate the wall time spent in each named method while the block runs."""
    spent: Counter = Counter()
    originals = {label: getattr(cls, name) for label, (cls, name) in parts.items()}

    def timer(label: str, method):
        def timed(*args, **kwargs):
            t0 = time.perf_counter()
            try:
                return method(*args, **kwargs)
            finally:
                spent[label] += time.perf_counter() - t0
        return timed

    for label, (cls, name) in parts.items():
        setattr(cls, name, timer(label, originals[label]))
    try:
        yield spent
    finally:
        for label, (cls, name) in parts.items():
            setattr(cls, name, originals[label])


def breakdown(duration: float) -> dict[str, float]:
    """Milliseconds of wall time per stand second in each part of a lockstep cycle."""
    from drivers.galil.client import Galil
    from drivers.galil.datarecord_stream import DataRecordStream
    from drivers.ni6259.task import Task
    from emulators.galil.controller import Controller
    from emulators.ni6259.card import NI6259Card
    from hil.recording import Recorder

    parts = {  # disjoint: none of them calls another
        "galil_servo_and_records": (Controller, "advance_to"),
        "card_scans": (NI6259Card, "_scan"),
        "card_frames_out": (NI6259Card, "_drain"),
        "daq_reads": (Task, "read_block"),
        "record_reads": (DataRecordStream, "read_block"),
        "galil_commands": (Galil, "command"),
        "recording": (Recorder, "tick"),
    }
    with _timed(parts) as spent:
        result = run(duration, None)
    ms = {k: 1e3 * spent[k] / duration for k in parts}
    ms["everything_else"] = 1e3 * result["wall_seconds"] / duration - sum(ms.values())
    return ms


def main() -> None:
    lock = run(30.0, None)
    spread = run(30.0, None, one_core=False)
    parts = breakdown(30.0)
    real = run(60.0, 1.0)
    print("lockstep wall time per stand second (15x allows 66.7 ms):")
    for k, v in parts.items():
        print(f"  {k:34s} {v:6.1f} ms")
    figures = {
        "lockstep_real_time_factor": round(lock["real_time_factor"], 2),
        "lockstep_spread_over_cores_real_time_factor": round(spread["real_time_factor"], 2),
        "lockstep_one_core_speedup": round(lock["real_time_factor"]
                                           / spread["real_time_factor"], 2),
        "lockstep_ms_per_stand_s": {k: round(v, 1) for k, v in parts.items()},
        "lockstep_recording_mb_per_stand_s": round(lock["recording_mb"] / 30.0, 3),
        "realtime_end": real["end"],
        "realtime_jitter_p50_ms": round(real["jitter_ms"].get("p50", float("nan")), 3),
        "realtime_jitter_p99_ms": round(real["jitter_ms"].get("p99", float("nan")), 3),
        "realtime_jitter_max_ms": round(real["jitter_ms"].get("max", float("nan")), 3),
        "realtime_cpu_percent": round(real["cpu_percent"], 1),
        "realtime_gaps": real["gaps"],
    }
    for k, v in figures.items():
        print(f"{k:36s} {v}")
    print(json.dumps(figures))


if __name__ == "__main__":
    main()
