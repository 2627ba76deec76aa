"""The recorder's writer process busy or stopped: a real-time loop's hand-over never waits for
it, a writer that falls behind stops a real-time run with the reason and holds a lockstep one
back, and nothing handed over is lost."""

from __future__ import annotations

import os
import signal
import threading
import time

import numpy as np

from drivers.streams import SampleBlock
from hil.records.recording import BACKLOG, Recorder, RecorderError, read_blocks


def second_of(t: float) -> SampleBlock:
    """One second of a 20 kHz, four-channel stream: 640 kB, ten times what a pipe holds."""
    n = 20000
    data = np.random.default_rng(int(t)).normal(size=(n, 4))
    return SampleBlock("daq_high", t, 20000.0, ("a", "b", "c", "d"), ("V",) * 4, data)


def test_a_stopped_writer_never_holds_up_the_loop(tmp_path) -> None:
    recorder = Recorder(tmp_path / "slow.tdms", {"scenario": "writer stopped"}, realtime=True)
    os.kill(recorder._process.pid, signal.SIGSTOP)  # a writer that cannot keep up
    handed: list[int] = []
    error: list[BaseException] = []

    def loop() -> None:  # the control loop's side: a block and a tick each second
        try:
            for second in range(BACKLOG + 5):
                recorder.add(second_of(float(second)))
                handed.append(second)
                recorder.tick(float(second + 1))
        except RecorderError as exc:
            error.append(exc)

    try:
        runner = threading.Thread(target=loop)
        runner.start()
        runner.join(timeout=60)  # a hand-over that waited on the pipe would still be here
        assert not runner.is_alive(), "the loop waited on a stopped writer"
        assert error, "a writer that falls behind must stop the run"
        assert "segments behind the run" in str(error[0])
        assert len(handed) <= BACKLOG + 2
    finally:
        os.kill(recorder._process.pid, signal.SIGCONT)
        recorder.close({"end": "writer behind"})
    blocks = read_blocks(tmp_path / "slow.tdms")["daq_high"]
    got = np.concatenate([b.data for b in blocks])
    want = np.concatenate([second_of(float(s)).data for s in handed])
    assert np.array_equal(got, want)  # every second the loop gave it is in the file


def test_a_busy_writer_catches_up_and_loses_nothing(tmp_path) -> None:
    seconds = 3
    recorder = Recorder(tmp_path / "busy.tdms", {"scenario": "writer busy"})
    os.kill(recorder._process.pid, signal.SIGSTOP)
    try:
        for second in range(seconds):
            recorder.add(second_of(float(second)))
            recorder.tick(float(second + 1))
    finally:
        os.kill(recorder._process.pid, signal.SIGCONT)
    recorder.close({"end": "complete"})
    blocks = read_blocks(tmp_path / "busy.tdms")["daq_high"]
    assert sum(b.n_samples for b in blocks) == seconds * 20000


def test_a_lockstep_run_waits_for_a_writer_behind(tmp_path) -> None:
    recorder = Recorder(tmp_path / "held.tdms", {"scenario": "lockstep, writer stopped"})
    os.kill(recorder._process.pid, signal.SIGSTOP)
    seconds = BACKLOG + 4
    error: list[BaseException] = []

    def loop() -> None:
        try:
            for second in range(seconds):
                recorder.add(second_of(float(second)))
                recorder.tick(float(second + 1))
        except RecorderError as exc:
            error.append(exc)

    runner = threading.Thread(target=loop)
    try:
        runner.start()
        for _ in range(600):  # until the loop has handed over all the backlog allows
            if recorder._in_flight >= BACKLOG or not runner.is_alive():
                break
            time.sleep(0.05)
        runner.join(timeout=0.5)
        assert runner.is_alive(), "a lockstep loop must wait for its writer, not run ahead"
        assert recorder._in_flight == BACKLOG
    finally:
        os.kill(recorder._process.pid, signal.SIGCONT)
    runner.join(timeout=60)
    assert not runner.is_alive() and not error
    recorder.close({"end": "complete"})
    blocks = read_blocks(tmp_path / "held.tdms")["daq_high"]
    assert sum(b.n_samples for b in blocks) == seconds * 20000
