"""Every way a run can end stops the stand: each end in a real subprocess (``hil run`` at
``--speed 1``) against the emulated controller reached over TCP, which is read afterwards
and must report every motor off and no torque on the load axis."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import psutil
import pytest
from stand_process import (
    Leftovers,
    assert_stopped,
    stand_state,
    start_emulated_stand,
    start_run,
    wait_for_heartbeat,
    wait_until_stopped,
    write_scenario,
)

from drivers.galil import Galil

#: a loaded machine starts a stand and a bridge slowly; every wait below has its own bound
pytestmark = pytest.mark.timeout(300)

EXIT_TRIP, EXIT_OPERATOR, EXIT_FAULT = 1, 3, 4
#: A test's subprocess ends within this; every wait below is bounded by it.
RUN_TIMEOUT = 120.0


@pytest.fixture(scope="module")
def stand():
    s = start_emulated_stand()
    yield s
    s.close()


@pytest.fixture(autouse=True)
def no_orphans():
    """After each test: no bridge, writer or emulator process but the module's stand, and
    no temporary file left in the temp folder."""
    snapshot = Leftovers()
    yield
    snapshot.check()


def finish(proc: subprocess.Popen) -> tuple[int, str]:
    """The exit status and the output, its lines joined (the console wraps at 80 columns)."""
    out, _ = proc.communicate(timeout=RUN_TIMEOUT)
    return proc.returncode, " ".join(out.split())


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP])
def test_a_signal_stops_the_stand(stand, tmp_path, sig) -> None:
    proc = start_run(write_scenario(tmp_path, stand), tmp_path, stand=stand)
    wait_for_heartbeat(stand.galil, proc=proc)
    proc.send_signal(sig)
    code, out = finish(proc)
    assert code == EXIT_OPERATOR, out
    assert f"operator: stopped by {sig.name}" in out
    assert "Traceback" not in out
    assert_stopped(stand_state(stand.galil))


def test_ctrl_c_twice_cannot_skip_the_safe_stop(stand, tmp_path) -> None:
    proc = start_run(write_scenario(tmp_path, stand), tmp_path, stand=stand)
    wait_for_heartbeat(stand.galil, proc=proc)
    for _ in range(3):
        proc.send_signal(signal.SIGINT)
        time.sleep(0.005)
    code, out = finish(proc)
    assert code == EXIT_OPERATOR, out
    assert "Traceback" not in out
    assert_stopped(stand_state(stand.galil))


INJECT = """\
import sys

import {module} as target

original = target.{cls}.{method}
calls = [0]


def failing(self, *args, **kwargs):
    calls[0] += 1
    if calls[0] > {after}:
        raise RuntimeError("injected failure in the {what}")
    return original(self, *args, **kwargs)


target.{cls}.{method} = failing
from hil.cli import main

sys.exit(main(sys.argv[1:]))
"""


@pytest.mark.parametrize(("what", "module", "cls", "method", "after"), [
    ("DAQ read", "drivers.ni6259.task", "Task", "read_block", 400),
    ("recorder", "hil.records.recording", "Recorder", "tick", 200),
    ("diagnoser", "hil.online.diagnoser", "OnlineDiagnosis", "__call__", 600),
])
def test_a_failing_part_stops_the_stand(stand, tmp_path, what, module, cls, method,
                                        after) -> None:
    script = tmp_path / "inject.py"
    script.write_text(INJECT.format(module=module, cls=cls, method=method, after=after,
                                    what=what))
    code, out = finish(start_run(write_scenario(tmp_path, stand), tmp_path, script))
    assert code == EXIT_FAULT, out
    assert f"fault: RuntimeError: injected failure in the {what}" in out
    assert "Traceback" not in out
    assert_stopped(stand_state(stand.galil))


def test_a_dead_writer_process_stops_the_stand(stand, tmp_path) -> None:
    proc = start_run(write_scenario(tmp_path, stand), tmp_path, stand=stand)
    wait_for_heartbeat(stand.galil, proc=proc)
    writers = [c for c in psutil.Process(proc.pid).children()
               if "hil.records.recording" in " ".join(c.cmdline())]
    assert len(writers) == 1
    writers[0].kill()
    code, out = finish(proc)
    assert code == EXIT_FAULT, out
    assert "TDMS writer process ended" in out or "Broken pipe" in out
    assert_stopped(stand_state(stand.galil))


@pytest.fixture
def small_disk(tmp_path):
    """A 3 MB tmpfs: the recording of a 120 s run (about 25 MB) cannot fit."""
    where = tmp_path / "small"
    where.mkdir()
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=3m", "tmpfs", str(where)],
                             capture_output=True).returncode == 0
    if not mounted:
        pytest.skip("a tmpfs cannot be mounted here (needs root)")
    yield where
    subprocess.run(["umount", "-l", str(where)], check=False)


@pytest.mark.parametrize("min_free_mb", [1.0, 0.0])
def test_a_full_disk_stops_the_stand(stand, tmp_path, small_disk, min_free_mb) -> None:
    """With a free-space floor the recorder stops the run before the disk fills; with none,
    the writer meets ENOSPC and its death stops the run."""
    scenario = write_scenario(tmp_path, stand,
                              extra_stand=f"[stand.recording]\nmin_free_mb = {min_free_mb}")
    code, out = finish(start_run(scenario, small_disk))
    assert code == EXIT_FAULT, out
    if min_free_mb:
        assert "low disk" in out
    assert_stopped(stand_state(stand.galil))


def test_kill_9_of_the_host_leaves_the_controller_to_its_watchdog(stand, tmp_path) -> None:
    proc = start_run(write_scenario(tmp_path, stand, watchdog_ms=100.0), tmp_path, stand=stand)
    wait_for_heartbeat(stand.galil, proc=proc)
    assert stand_state(stand.galil)["off_B"] == 0  # the test axis is running
    proc.kill()
    proc.wait(timeout=RUN_TIMEOUT)
    proc.stdout.close()
    assert_stopped(wait_until_stopped(stand.galil))
    with Galil.open(stand.galil, timeout=2.0) as g:
        seen, fired = g.number("MG ht"), g.number("MG hf")  # controller TIME, samples
        period = 1000.0 / 1024  # ms per servo sample at TM 1000
        # fired 4 checks of WT 25 after it last saw the heartbeat change, which was at most
        # one check after the host's last heartbeat: within 1.25 timeouts of it
        assert 100.0 <= (fired - seen) * period <= 110.0


def test_kill_9_leaves_no_spawned_stand_behind(tmp_path) -> None:
    """A real-time run on the emulated stand spawns it; killing the run ends it too."""
    proc = subprocess.Popen([sys.executable, "-m", "hil.cli", "run", "sine_60s", "--speed", "1",
                             "--out", str(tmp_path)], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, start_new_session=True)
    deadline = time.monotonic() + RUN_TIMEOUT
    parent = psutil.Process(proc.pid)
    children: list[psutil.Process] = []
    while time.monotonic() < deadline and len(children) < 2:
        children = parent.children()  # the emulated stand and the TDMS writer
        time.sleep(0.2)
    assert len(children) == 2, [c.cmdline() for c in children]
    time.sleep(1.0)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=RUN_TIMEOUT)
    proc.stdout.close()
    _, alive = psutil.wait_procs(children, timeout=30)
    assert not alive, [c.cmdline() for c in alive]

