"""A lockstep stand's threads go to one core, a second stand to another, and back after."""

from __future__ import annotations

import os
import subprocess
import sys
import threading

import pytest

from hil.stand import one_core

pytestmark = pytest.mark.skipif(
    not hasattr(os, "sched_setaffinity") or len(os.sched_getaffinity(0)) < 2,
    reason="needs Linux and two cores",
)


def _affinity_of_new_thread() -> set[int]:
    seen: list[set[int]] = []
    worker = threading.Thread(target=lambda: seen.append(os.sched_getaffinity(0)))
    worker.start()
    worker.join(timeout=5.0)
    return seen[0]


def test_pinning_takes_one_free_core_for_this_thread_and_its_new_threads_then_undoes_it():
    before = os.sched_getaffinity(0)
    release = one_core.pin()
    try:
        pinned = os.sched_getaffinity(0)
        if pinned == before:
            pytest.skip("every core is claimed by another lockstep stand on this machine")
        assert len(pinned) == 1 and pinned <= before
        assert _affinity_of_new_thread() == pinned  # the emulators' threads inherit it
        # another process's stand (as a campaign's other worker) gets another core
        other = subprocess.run(
            [sys.executable, "-c", "import os; from hil.stand import one_core; one_core.pin(); "
             "print(*os.sched_getaffinity(0))"],
            capture_output=True, text=True, timeout=60, check=True,
            preexec_fn=lambda: os.sched_setaffinity(0, before)).stdout.split()
        other_cores = {int(c) for c in other}
        if other_cores == before:
            pytest.skip("the other cores are claimed by lockstep runs outside this test")
        assert len(other_cores) == 1 and other_cores.isdisjoint(pinned)
        assert os.sched_getaffinity(0) == pinned
    finally:
        release()
    assert os.sched_getaffinity(0) == before


def test_a_lockstep_stand_is_pinned_while_it_runs_and_unpinned_when_closed(tmp_path):
    from hil.records.recording import Recorder
    from hil.scenario.config import load_scenario
    from hil.stand.assembly import assemble

    before = os.sched_getaffinity(0)
    bench = assemble(load_scenario("sine_60s"), None)
    try:
        during = os.sched_getaffinity(0)
        bench.galil.command("TPA")  # the emulator's threads answer from the same core
        recorder = Recorder(tmp_path / "r.tdms", {})
        try:  # the TDMS writer works beside the stand, not on its core
            assert os.sched_getaffinity(recorder._process.pid) == before
        finally:
            recorder.close()
    finally:
        bench.close()
    assert len(during) == 1 or during == before  # unpinned only if no core was free
    assert os.sched_getaffinity(0) == before
