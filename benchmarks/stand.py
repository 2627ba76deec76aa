"""The whole stand's speed: lockstep real-time factor with recording, and real-time jitter.

1. Lockstep: 30 s of the sine-under-load scenario on the emulated stand with every stream
   recorded to TDMS and the Galil data record at its full rate (DR every 2 samples), as a
   real-time factor (stand seconds per wall second).
2. Real time: 60 s of the same on the real-time clock, emulators in their own threads: the
   control loop's lateness against its 100 Hz schedule (p50, p99, max), the process's CPU use
   (both cores = 200 %) and DAQ frames lost.

Prints a table and, last, one JSON line.
"""

from __future__ import annotations

import json
import os
import resource
import tempfile
import time
from dataclasses import replace
from pathlib import Path


def _scenario(duration: float):
    from hil.config import load_scenario

    sc = load_scenario("sine_60s")
    sc.profile = replace(sc.profile, duration=duration)
    return sc


def run(duration: float, speed: float | None) -> dict:
    from hil.assembly import assemble
    from hil.recording import Recorder
    from hil.runner import StandRun

    sc = _scenario(duration)
    folder = Path(tempfile.mkdtemp(prefix="hil-bench-"))
    bench = assemble(sc, speed)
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


def main() -> None:
    lock = run(30.0, None)
    real = run(60.0, 1.0)
    figures = {
        "lockstep_real_time_factor": round(lock["real_time_factor"], 2),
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
