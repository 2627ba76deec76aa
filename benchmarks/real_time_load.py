"""Real time on a busy machine: a real-time ``hil run`` with CPU-bound processes beside it.

Each round runs the same short real-time scenario (the sine of ``sine_60s`` for a few seconds,
recorded, diagnosed) as a user runs it, first on a quiet machine (the baseline) and then with
one busy process per core (``while True: x += 1``), alternated. It reports, per condition, how
many runs completed and the control loop's lateness (p99 and max, as the run prints it), so a
stall that trips the controller's watchdog (stop code 7) shows as a run that did not complete.

Prints a table and, last, one JSON line.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

HOG = "import time\nend = time.time() + 600\nx = 0\nwhile time.time() < end:\n    x += 1\n"
LATENESS = re.compile(r"loop lateness p50 ([\d.]+) ms, p99 ([\d.]+) ms, max ([\d.]+) ms")


def _scenario(folder: Path, seconds: float) -> Path:
    path = folder / "busy.toml"
    path.write_text('name = "busy"\nseed = 1\nactuator = "faulty"\n\n[profile]\n'
                    'shape = "sine"\namplitude = 0.04\nfrequency = 0.25\nmotion = 0.0\n'
                    f'load = 133.4\nduration = {seconds}\n')
    return path


def one_run(scenario: Path, out: Path, hogs: int) -> dict:
    """One real-time run with ``hogs`` busy processes beside it: completed, lateness."""
    busy = [subprocess.Popen([sys.executable, "-c", HOG]) for _ in range(hogs)]
    try:
        run = subprocess.run([sys.executable, "-m", "hil.cli", "run", str(scenario),
                              "--speed", "1", "--out", str(out)],
                             capture_output=True, text=True, timeout=300)
    finally:
        for p in busy:
            p.kill()
            p.wait()
    text = " ".join(run.stdout.split())
    m = LATENESS.search(text)
    return {"completed": run.returncode == 0,
            "p99_ms": float(m.group(2)) if m else None,
            "max_ms": float(m.group(3)) if m else None}


def main() -> None:
    """Alternate quiet and busy real-time runs; print the figures."""
    rounds = int(sys.argv[1]) if len(sys.argv) > 1 else 3
    seconds = 6.0
    cores = len(os.sched_getaffinity(0))
    results: dict[str, list[dict]] = {"quiet": [], f"{cores} busy processes": []}
    with tempfile.TemporaryDirectory() as tmp:
        scenario = _scenario(Path(tmp), seconds)
        for k in range(rounds):
            for name, hogs in (("quiet", 0), (f"{cores} busy processes", cores)):
                results[name].append(one_run(scenario, Path(tmp) / f"{k}-{hogs}", hogs))
    figures = {}
    for name, runs in results.items():
        figures[name] = {
            "completed": f"{sum(r['completed'] for r in runs)} of {len(runs)}",
            "lateness_p99_ms": [r["p99_ms"] for r in runs],
            "lateness_max_ms": [r["max_ms"] for r in runs],
        }
        f = figures[name]
        print(f"{name:20s} completed {f['completed']:8s} p99 {f['lateness_p99_ms']} ms, "
              f"max {f['lateness_max_ms']} ms")
    print(json.dumps({"seconds": seconds, "rounds": rounds, **figures}))


if __name__ == "__main__":
    main()
