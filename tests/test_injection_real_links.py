"""Sensor faults on real links: injected in the host's data path and recorded as such, while
the loop and the safety supervisor act on the sensors' own readings; component faults are
refused. The "real" stand is an emulated one in a process of its own, reached over its
TCP and CAN links as a lab's would be, and started without any fault."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
from stand_process import start_emulated_stand, write_scenario

from hil.records.recording import read_blocks, read_events, read_properties

BIAS = """
[[fault]]
kind = "bias"
sensor = "tc_housing_faulty"
onset = 2.0
magnitude = 5.0
"""


def _run(scenario, out) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "hil.cli", "run", str(scenario), "--speed", "1",
                           "--out", str(out)], capture_output=True, text=True, timeout=180)


def test_a_sensor_bias_on_real_links_is_in_the_data_not_in_the_safety_path(tmp_path) -> None:
    stand = start_emulated_stand()
    try:
        # the abort sits between the housing's real 25 °C and the biased 30 °C reading. This
        # test is about where the bias goes, not about keeping time: in full suites on the CI
        # kind the whole machine stalls for about a second now and then, past the watchdog's
        # and the stall trip's 1 s and the 8 mm position-error limit, so all three are wider
        scenario = write_scenario(tmp_path, stand, name="biased", duration=6.0,
                                  safety="late_fraction = 1.0\ntemperature_abort = 28.0\n"
                                         "stall_timeout = 3.0",
                                  extra_stand="error_limit = 200000\n" + BIAS,
                                  watchdog_ms=3000.0)
        run = _run(scenario, tmp_path)
    finally:
        stand.close()
    assert run.returncode == 0, run.stdout + run.stderr  # the supervisor saw 25 °C: no trip
    path = tmp_path / "hil-biased.tdms"
    props = read_properties(path)
    assert props["faults_injected_in"] == "host data path"
    low = read_blocks(path)["daq_low"]
    t = np.concatenate([b.times() for b in low])
    t -= t[0]
    faulty = np.concatenate([b.column("tc_housing_faulty") for b in low])
    nominal = np.concatenate([b.column("tc_housing_nominal") for b in low])
    before, after = t < 1.9, t > 2.1
    assert abs(np.mean(faulty[before]) - np.mean(nominal[before])) < 1.0
    assert np.mean(faulty[after]) - np.mean(nominal[after]) > 4.0  # the recorded reading
    (injected,) = [(t, text) for t, kind, text in read_events(path) if kind == "injected.bias"]
    assert "tc_housing_faulty injected in the host's data path" in injected[1]


def test_a_component_fault_on_real_links_is_refused(tmp_path) -> None:
    stand = start_emulated_stand()
    try:
        scenario = write_scenario(tmp_path, stand, name="jammed", duration=6.0,
                                  extra_stand='\n[[fault]]\nkind = "jam"\nactuator = "faulty"\n'
                                              'onset = 1.0\nmagnitude = 0.5\n')
        run = _run(scenario, tmp_path)
    finally:
        stand.close()
    assert run.returncode == 2, run.stdout + run.stderr
    assert "a component fault cannot be injected on real links" in run.stderr
    assert not list(tmp_path.glob("*.tdms"))
