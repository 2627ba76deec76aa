"""Recordings that are not whole: a damaged segment costs that segment, a file that is not a
run's recording is refused by ``hil diagnose`` and ``hil prognose`` with the missing streams."""

from __future__ import annotations

import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from nptdms import ChannelObject, GroupObject, RootObject, TdmsWriter

from hil.records.recording import Recorder, damage, read_blocks
from hil.scenario.config import load_scenario
from hil.stand.assembly import assemble
from hil.stand.runner import StandRun


@pytest.fixture(scope="module")
def recording(tmp_path_factory) -> Path:
    """Six seconds of the sine scenario, recorded: six one-second segments and a last one."""
    sc = load_scenario("sine_60s")
    sc.profile = replace(sc.profile, duration=6.0)
    path = tmp_path_factory.mktemp("rec") / "six.tdms"
    bench = assemble(sc)
    recorder = Recorder(path, {"scenario": sc.name})
    try:
        StandRun(sc, bench, recorder).run()
    finally:
        bench.close()
        recorder.close({"end": "complete"})
    return path


def segment_starts(data: bytes) -> list[int]:
    starts, pos = [], data.find(b"TDSm")
    while pos >= 0:
        starts.append(pos)
        pos = data.find(b"TDSm", pos + 4)
    return starts


def hil(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "hil.cli", *args], capture_output=True,
                          text=True, timeout=300)


def test_a_damaged_segment_costs_only_itself(recording, tmp_path) -> None:
    data = bytearray(recording.read_bytes())
    starts = segment_starts(bytes(data))
    assert len(starts) >= 6
    bad = starts[3]
    data[bad + 40: bad + 200] = b"\xff" * 160  # its metadata garbled
    broken = tmp_path / "broken.tdms"
    broken.write_bytes(bytes(data))
    whole, damaged = read_blocks(recording), read_blocks(broken)
    lost = damage(broken)
    assert len(lost) == 1 and "segment 4" in lost[0] and "damaged" in lost[0]
    for stream, blocks in whole.items():
        n_whole = sum(b.n_samples for b in blocks)
        n_kept = sum(b.n_samples for b in damaged[stream])
        assert 0 < n_kept < n_whole  # one second of it is gone, the rest is there
        kept = {round(b.t_first, 6) for b in damaged[stream]}
        assert kept <= {round(b.t_first, 6) for b in blocks}
    run = hil("diagnose", str(broken))
    assert run.returncode == 0, run.stderr
    assert f"warning: {broken}: segment 4" in run.stderr
    assert "Traceback" not in run.stderr


def test_a_cut_short_recording_keeps_its_whole_seconds(recording, tmp_path) -> None:
    data = recording.read_bytes()
    cut = tmp_path / "cut.tdms"
    cut.write_bytes(data[: segment_starts(data)[-2] + 100])
    blocks = read_blocks(cut)
    assert blocks["daq_low"] and sum(b.n_samples for b in blocks["daq_low"]) >= 4000


def _write(path: Path, groups: dict[str, dict[str, np.ndarray]]) -> None:
    with TdmsWriter(str(path)) as w:
        objects = [RootObject({"author": "not hil"})]
        for group, channels in groups.items():
            objects.append(GroupObject(group))
            objects += [ChannelObject(group, name, values) for name, values in channels.items()]
        w.write_segment(objects)


@pytest.mark.parametrize("kind", ["empty", "header only", "foreign"])
@pytest.mark.parametrize("command", ["diagnose", "prognose"])
def test_a_file_that_is_not_a_run_is_refused(tmp_path, kind, command) -> None:
    path = tmp_path / f"{kind.replace(' ', '_')}.tdms"
    if kind == "empty":
        path.write_bytes(b"")
    elif kind == "header only":
        _write(path, {})
    else:  # what a LabVIEW logger writes: a group of voltages
        _write(path, {"Voltage": {"ai0": np.linspace(0, 1, 100)}})
    run = hil(command, str(path))
    assert run.returncode == 2, run.stdout + run.stderr
    assert "Traceback" not in run.stderr
    if kind != "empty":
        assert "daq_low" in run.stderr and "not a recording of a hil run" in run.stderr
