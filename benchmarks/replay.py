"""Flight replay speed: the adapter against a bare pymavlink read loop, and into the stand.

1. Adapter throughput in flight-seconds per wall-second (read the log on vehicle time, map to
   setpoints at 100 Hz) next to a bare ``recv_match`` loop over the same log in the same run.
2. End-to-end replay: the same flight driving the lockstep emulated stand with recording, as a
   real-time factor.

Uses ../shared/data/flightlogs/vtol.tlog when it is there, else a generated 200 s flight.
Prints a table and, last, one JSON line.
"""

from __future__ import annotations

import json
import tempfile
import time
from pathlib import Path

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data" / "flightlogs" / "vtol.tlog"


def bare_read(path: Path) -> float:
    """Seconds for pymavlink alone to read every message of ``path``: the baseline."""
    from pymavlink import mavutil

    t = time.perf_counter()
    log = mavutil.mavlogfile(str(path))
    while log.recv_match(blocking=False) is not None:
        pass
    log.close()
    return time.perf_counter() - t


def adapter_read(path: Path) -> tuple[float, float]:
    """Seconds to read and map ``path`` through the adapter, and the flight's seconds."""
    from drivers.mavlink import read_log
    from hil.flight.aircraft import AircraftAdapter, load_config

    t = time.perf_counter()
    log = read_log(path)
    sp = AircraftAdapter(load_config(), log.params).setpoints(log.state, 100.0)
    return time.perf_counter() - t, sp.n_samples / 100.0


def stand_replay(path: Path, seconds: float = 30.0) -> float:
    """Stand seconds per wall second replaying ``seconds`` of ``path`` in lockstep."""
    from hil.flight.aircraft import FlightProfile
    from hil.flight.replay import replay_scenario
    from hil.records.recording import Recorder
    from hil.stand.assembly import assemble
    from hil.stand.runner import StandRun

    sc, inputs = replay_scenario(path)
    profile = sc.profile
    sc.profile = FlightProfile(profile.block, duration=min(seconds, profile.duration))
    folder = Path(tempfile.mkdtemp(prefix="hil-replay-"))
    bench = assemble(sc)
    recorder = Recorder(folder / "replay.tdms", {"scenario": sc.name})
    for block in inputs.blocks:
        recorder.add(block)
    t = time.perf_counter()
    try:
        result = StandRun(sc, bench, recorder).run()
    finally:
        bench.close()
        recorder.close()
    return result.t_end / (time.perf_counter() - t)


def main() -> None:
    """The replay's read, adapter and stand rates against bare pymavlink; print the figures."""
    if SHARED.is_file():
        path = SHARED
    else:
        from drivers.mavlink.synthetic import make_tlog

        path = make_tlog(Path(tempfile.mkdtemp()) / "synthetic.tlog", seconds=200.0)
    bare = min(bare_read(path) for _ in range(3))
    runs = [adapter_read(path) for _ in range(3)]
    adapter = min(r[0] for r in runs)
    flight_seconds = runs[0][1]
    figures = {
        "log": path.name,
        "flight_seconds": round(flight_seconds, 1),
        "adapter_flight_s_per_wall_s": round(flight_seconds / adapter, 1),
        "bare_pymavlink_flight_s_per_wall_s": round(flight_seconds / bare, 1),
        "ratio_to_bare": round(bare / adapter, 3),
        "stand_replay_real_time_factor": round(stand_replay(path), 2),
    }
    for k, v in figures.items():
        print(f"{k:36s} {v}")
    print(json.dumps(figures))


if __name__ == "__main__":
    main()
