"""The paper's data-collection policy (Sec. III.D): low-rate streams continuously, 20 kHz
snapshots, and the channels a detected fault calls for continuously from just before it."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
from nptdms import TdmsFile

from drivers.streams import SampleBlock
from hil.records.collection import CollectionPolicy, PolicyRecorder
from hil.records.recording import read_blocks, read_properties

RATE = 20000.0
DEMO = Path(__file__).parents[1] / "hil" / "data" / "scenarios" / "demo.toml"


class Kept:
    """What a recorder was handed."""

    def __init__(self) -> None:
        self.blocks: list[SampleBlock] = []
        self.events: list[tuple[float, str, str]] = []

    def add(self, block: SampleBlock) -> None:
        self.blocks.append(block)

    def event(self, t: float, kind: str, text: str) -> None:
        self.events.append((t, kind, text))


def _high(t0: float, n: int = 2000) -> SampleBlock:
    times = t0 + np.arange(n) / RATE
    return SampleBlock("daq_high", t0, RATE, ("accel_nominal", "accel_faulty"), ("V", "V"),
                       np.column_stack([np.sin(times), np.cos(times)]))


def _times(blocks: list[SampleBlock], channel: str) -> np.ndarray:
    return np.concatenate([b.times() for b in blocks if channel in b.channels])


def test_snapshots_and_a_triggered_stretch_hold_each_sample_once() -> None:
    policy = CollectionPolicy(mode="paper", snapshot_seconds=1.0, snapshot_interval=10.0,
                              pre_trigger_seconds=2.0, triggered_seconds=5.0,
                              relevant={"jam": ("accel_{actuator}",)})
    kept = Kept()
    recorder = PolicyRecorder(kept, policy, "faulty")
    low = SampleBlock("daq_low", 0.0, 1000.0, ("load_cell",), ("V",), np.zeros((100, 1)))
    for k in range(300):  # 30 s of 0.1 s blocks; the detection is seen 1.5 s after it
        t = k * 0.1
        recorder.add(_high(t))
        recorder.add(low)
        if abs(t - 22.5) < 1e-9:
            recorder.event(21.0, "diagnosis.model1.detection", "fault detected", ("jam",))
    assert sum(b.stream == "daq_low" for b in kept.blocks) == 300  # low rate: all of it
    snaps = [b for b in kept.blocks if b.stream == "daq_high"]
    triggered = [b for b in kept.blocks if b.stream == "daq_high.triggered"]
    starts = sorted({round(b.t0) for b in snaps if abs(b.t0 - round(b.t0)) < 1e-9})
    assert {0, 10, 20} <= set(starts)  # a snapshot every ten seconds
    snap_t = _times(snaps, "accel_faulty")
    trig_t = _times(triggered, "accel_faulty")
    assert all(b.channels == ("accel_faulty",) for b in triggered)  # the jam's channel only
    assert trig_t.min() >= 19.0 - 1e-9 and trig_t.max() < 26.0  # 2 s before, 5 s after
    both = np.concatenate([snap_t, trig_t])
    assert np.unique(np.round(both * RATE)).size == both.size  # no sample twice
    # and together they hold every sample of [19, 26): the onset and after it
    window = both[(both >= 19.0 - 1e-9) & (both < 26.0 - 1e-9)]
    assert window.size == round(7.0 * RATE)
    assert any(kind == "recording.triggered" for _, kind, _ in kept.events)


def test_a_policy_recording_diagnoses_as_the_full_rate_one(tmp_path) -> None:
    """The demo's jam for 40 s, recorded under each policy: the paper's keeps a fraction of
    the bytes, shows its policy, holds snapshots as waveforms of their own and the triggered
    channel as its own group, and ``hil diagnose`` gives the same diagnosis on both."""
    results = {}
    for policy in ("full", "paper"):
        text = DEMO.read_text().replace("duration = 1200.0", "duration = 40.0").replace(
            'policy = "paper"', f'policy = "{policy}"\nsnapshot_interval = 15.0').replace(
            'name = "demo"', f'name = "{policy}"')
        scenario = tmp_path / f"{policy}.toml"
        scenario.write_text(text)
        run = subprocess.run([sys.executable, "-m", "hil.cli", "run", str(scenario), "--out",
                              str(tmp_path)], capture_output=True, text=True, timeout=300)
        assert run.returncode == 0, run.stdout + run.stderr
        tdms = tmp_path / f"hil-{policy}.tdms"
        out = tmp_path / f"{policy}-diagnosis.json"
        diag = subprocess.run([sys.executable, "-m", "hil.cli", "diagnose", str(tdms),
                               "--json", str(out)], capture_output=True, text=True, timeout=300)
        assert diag.returncode == 0, diag.stdout + diag.stderr
        results[policy] = (tdms, json.loads(out.read_text()))
    (full, full_diag), (paper, paper_diag) = results["full"], results["paper"]
    assert paper_diag["diagnosis"] == full_diag["diagnosis"]
    assert paper_diag["events"] == full_diag["events"]
    assert paper_diag["diagnosis"]["candidates"] == ["jam"]
    assert paper.stat().st_size < 0.5 * full.stat().st_size
    assert "snapshots of 1 s every 15 s" in str(read_properties(paper)["collection_policy"])
    groups = {g.name: g for g in TdmsFile.read(paper).groups()}
    assert {"daq_high", "daq_high~1", "daq_high~2", "daq_high.triggered"} <= set(groups)
    assert groups["daq_high~1"]["accel_faulty"].properties["wf_start_offset"] >= 15.0
    assert groups["daq_high.triggered"].properties["stream"] == "daq_high"
    high = read_blocks(paper)["daq_high"]
    assert {b.channels for b in high} == {("accel_nominal", "accel_faulty"), ("accel_faulty",)}
    assert "collection paper" in (tmp_path / "hil-paper.txt").read_text()
    # the diagnoser tree in eager mode (every feature first) ends where lazy mode does
    eager = tmp_path / "eager.json"
    done = subprocess.run([sys.executable, "-m", "hil.cli", "diagnose", str(paper), "--tree",
                           "eager", "--search", "depth_first", "--json", str(eager)],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    eager_diag = json.loads(eager.read_text())
    assert eager_diag["tree"] == "eager"
    assert eager_diag["diagnosis"]["candidates"] == paper_diag["diagnosis"]["candidates"]
