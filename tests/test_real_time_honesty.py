"""A real-time run that does not keep time says so: on real links it trips, on an emulated
stand it is marked degraded; a stand whose process does not come up is a clear error."""

from __future__ import annotations

import subprocess
import sys

import pytest
from stand_process import (
    assert_stopped,
    stand_state,
    start_emulated_stand,
    start_run,
    write_scenario,
)

#: Each recorder tick sleeps this long: the loop's 10 ms cycle can no longer be kept.
SLOW = """\
import sys
import time

import hil.records.recording as target

original = target.Recorder.tick


def slow(self, t):
    time.sleep(0.025)
    return original(self, t)


target.Recorder.tick = slow
from hil.cli import main

sys.exit(main(sys.argv[1:]))
"""


@pytest.fixture
def slow_script(tmp_path):
    path = tmp_path / "slow.py"
    path.write_text(SLOW)
    return path


def test_a_late_loop_on_real_links_trips(tmp_path, slow_script) -> None:
    stand = start_emulated_stand()
    try:
        scenario = write_scenario(tmp_path, stand, safety="")  # the default budget
        run = start_run(scenario, tmp_path, slow_script, stand=stand)
        out, _ = run.communicate(timeout=120)
        assert run.returncode == 1, out
        assert "lateness: the loop was late by more than 5 ms" in " ".join(out.split())
        assert_stopped(stand_state(stand.galil))
    finally:
        stand.close()


def test_a_late_loop_on_an_emulated_stand_is_marked_degraded(tmp_path, slow_script) -> None:
    scenario = tmp_path / "short.toml"
    # the controller's watchdog is the subject of other tests: here a loaded machine's
    # 100 ms stall would fire it and end the run before the degraded mark is judged
    scenario.write_text('name = "short"\n[profile]\nshape = "sine"\nmotion = 0.0\n'
                        'duration = 4.0\n[stand.galil]\nwatchdog_ms = 2000.0\n')
    run = subprocess.run([sys.executable, str(slow_script), "run", str(scenario), "--speed", "1",
                          "--out", str(tmp_path)], capture_output=True, text=True, timeout=180)
    assert run.returncode == 0, run.stdout + run.stderr
    out = " ".join(run.stdout.split())  # the console wraps at 80 columns
    assert "degraded: degraded at t =" in out
    assert "not those of a run that kept real time" in out


def test_a_stand_that_does_not_come_up_is_named(tmp_path) -> None:
    scenario = tmp_path / "slow_start.toml"
    scenario.write_text('name = "slow_start"\n[profile]\nshape = "sine"\nduration = 4.0\n'
                        '[stand.links]\ngalil = "emulated"\ndaq = "emulated"\n'
                        'start_timeout = 0.2\n')
    run = subprocess.run([sys.executable, "-m", "hil.cli", "run", str(scenario), "--speed", "1",
                          "--out", str(tmp_path)], capture_output=True, text=True, timeout=120)
    assert run.returncode == 4, run.stdout + run.stderr
    assert "did not come up within 0.2 s" in " ".join(run.stdout.split())
    assert "Traceback" not in run.stdout + run.stderr
