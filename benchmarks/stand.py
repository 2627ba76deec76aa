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

With ``--view``, only the live view's cost: lockstep speed and real-time jitter with the
view served (and a headless browser on it, where Debian's chromium is installed) against
without, interleaved.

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
    from hil.scenario.config import load_scenario

    sc = load_scenario("sine_60s")
    sc.profile = replace(sc.profile, duration=duration)
    return sc


def run(duration: float, speed: float | None, one_core: bool = True,
        view: bool = False) -> dict:
    """One run, with or without the live view.

    ``view``: with the live view served and a headless browser showing it (when Debian's chromium is
    there), as ``--view`` runs.
    """
    from hil.records.recording import Recorder
    from hil.stand.assembly import assemble
    from hil.stand.runner import StandRun

    sc = _scenario(duration)
    folder = Path(tempfile.mkdtemp(prefix="hil-bench-"))
    bench = assemble(sc, speed, one_core=one_core)
    recorder = Recorder(folder / "bench.tdms", {"scenario": sc.name})
    feed = browser = None
    if view:
        from hil.view.feed import ViewFeed, ViewTap
        from hil.view.model import ViewConfig

        feed = ViewFeed("127.0.0.1:0", ViewConfig.of(sc.stand, sc.actuator, sc.safety,
                                                      title=sc.name), lambda: None)
        recorder = ViewTap(recorder, feed)
        browser = _browser(feed.url)
    run = StandRun(sc, bench, recorder)
    cpu0 = resource.getrusage(resource.RUSAGE_SELF)
    t0 = time.perf_counter()
    try:
        result = run.run()
        wall = time.perf_counter() - t0  # the run itself: not the view's wind-down after it
        cpu1 = resource.getrusage(resource.RUSAGE_SELF)
    finally:
        bench.close()
        recorder.close()
        if feed is not None:
            feed.close()
        if browser is not None:
            browser.quit()
    cpu = (cpu1.ru_utime - cpu0.ru_utime) + (cpu1.ru_stime - cpu0.ru_stime)
    size = os.path.getsize(folder / "bench.tdms")
    gaps = sum(t.in_stream.gaps for t in run.tasks)
    return {"end": result.end, "stand_seconds": result.t_end, "wall_seconds": wall,
            "real_time_factor": result.t_end / wall, "cpu_percent": 100 * cpu / wall,
            "jitter_ms": result.loop_jitter_ms, "recording_mb": size / 1e6, "gaps": gaps}


def _browser(url: str, niceness: int = 0):
    """A headless chromium on the view's page, or None where there is none.

    ``niceness``: the browser started at that niceness (as an operator sharing the stand's machine
    would start it: ``nice -n 10 chromium``).
    """
    import shutil

    if not (shutil.which("chromium") and shutil.which("chromedriver")):
        return None
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = shutil.which("chromium")
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage"):
        options.add_argument(arg)
    popen = {"preexec_fn": lambda: os.nice(niceness)} if niceness else {}
    driver = webdriver.Chrome(service=Service(shutil.which("chromedriver"), popen_kw=popen),
                              options=options)
    driver.get(url)
    # the page is built once BokehJS has its document: measured from there, as a browser
    # left open on the stand would be
    deadline = time.monotonic() + 30.0
    while time.monotonic() < deadline and not driver.execute_script(
            "return Bokeh.documents.length > 0 && "
            "Bokeh.documents[0].get_model_by_name('rows') !== null;"):
        time.sleep(0.1)
    time.sleep(1.0)
    return driver


def view_overhead(rounds: int = 3) -> dict:
    """Lockstep speed and real-time jitter with the live view against without.

    Interleaved, since this machine's speed drifts: medians of ``rounds`` triples — no view, the
    view served with no browser on it, the view with a headless browser showing it — and one
    real-time triple. The browser's own rendering shares this machine's two cores with the stand.
    """
    import statistics

    global _browser
    with_browser = _browser
    kinds = {"without_view": {}, "view_no_browser": {"view": True},
             "view_and_browser": {"view": True}, "view_and_niced_browser": {"view": True}}
    lock: dict[str, list[float]] = {k: [] for k in kinds}
    real: dict[str, dict] = {}
    for n in range(rounds + 1):
        for kind, options in kinds.items():
            _browser = {"view_and_browser": with_browser,
                        "view_and_niced_browser": lambda url: with_browser(url, 10)}.get(
                kind, lambda url: None)
            if n < rounds:
                lock[kind].append(run(60.0, None, **options)["real_time_factor"])
            else:
                real[kind] = run(30.0, 1.0, **options)
    _browser = with_browser
    base = statistics.median(lock["without_view"])
    out: dict[str, float] = {}
    for kind in kinds:
        factor = statistics.median(lock[kind])
        out[f"lockstep_factor_{kind}"] = round(factor, 2)
        out[f"lockstep_rounds_{kind}"] = [round(f, 2) for f in lock[kind]]  # phases show here
        out[f"lockstep_{kind}_over_without"] = round(factor / base, 3)
        out[f"realtime_jitter_p99_ms_{kind}"] = round(real[kind]["jitter_ms"].get("p99", 0.0), 3)
        out[f"realtime_cpu_percent_{kind}"] = round(real[kind]["cpu_percent"], 1)
    return out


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
    from hil.records.recording import Recorder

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
    """Lockstep speed and real-time jitter (``--view``: the live view's cost); print the figures."""
    import sys

    if "--view" in sys.argv[1:]:  # only the live view's cost
        figures = view_overhead()
        for k, v in figures.items():
            print(f"{k:40s} {v}")
        print(json.dumps(figures))
        return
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
