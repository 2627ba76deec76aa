"""gclib's Python API without gclib: scripts written for Galil's library, changed only in
their import line, run against the emulator (in a subprocess, over TCP and the pty)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from drivers.clock import RealTimeClock
from drivers.galil import gclib
from emulators.galil import DMC4030, GalilServer, PtyServer

SCRIPTS = Path(__file__).parent / "data" / "gclib_scripts"
ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture
def live_controller():
    ctl = DMC4030()
    ctl.start_realtime(RealTimeClock())
    yield ctl
    ctl.stop_realtime()


def _run(script: str, address: str) -> list[str]:
    done = subprocess.run([sys.executable, str(SCRIPTS / script), address], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr
    return done.stdout.splitlines()


def test_the_gclib_example_runs_over_tcp(live_controller) -> None:
    server = GalilServer(live_controller, host="127.0.0.1", port=0)
    try:
        out = _run("example.py", f"127.0.0.1:{server.port}")
    finally:
        server.close()
    text = "\n".join(out)
    assert out[0].startswith("gclib version: py.")
    assert out[1] == f"127.0.0.1:{server.port}, DMC4030 Rev 1.2h, 4030"
    assert "Error: question mark returned by controller" in text
    assert "TC1: 1 Unrecognized command" in text
    assert "Position after PR 4000: 4000" in text
    assert "Program: ['#A', 'MG \"Hello from a program\"', 'value=42', 'EN']" in text
    assert "Message: Hello from a program" in text
    assert "Variable: 42.0000" in text
    assert "Array: [1.0, 2.0, 3.5, 4.0, 5.0, 6.0, 7.0, 8.0]" in text
    assert "Array error: array not dimensioned on controller or wrong size" in text
    assert "Record RP A: 4000" in text
    assert "Timeout: 1000" in text and "Timeout restored: 5000" in text
    assert out[-1] == "done"


def test_the_gclib_example_runs_over_the_serial_port(live_controller) -> None:
    server = PtyServer(live_controller)
    try:
        out = _run("example.py", f"{server.path} --baud 115200")
    finally:
        server.close()
    assert "Position after PR 4000: 4000" in out
    assert "Array: [1.0, 2.0, 3.5, 4.0, 5.0, 6.0, 7.0, 8.0]" in out
    assert out[-1] == "done"


@pytest.mark.parametrize(("address", "target", "options"), [
    ("192.168.0.2 --direct -s ALL", "192.168.0.2", {"direct": "1", "subscribe": "ALL"}),
    ("192.168.0.2 -t 1000 -d", "192.168.0.2", {"timeout": "1000", "direct": "1"}),
    ("/dev/ttyUSB0 --baud 115200", "/dev/ttyUSB0", {"baud": "115200"}),
    ("--address 10.0.0.5 --subscribe MG", "10.0.0.5", {"address": "10.0.0.5",
                                                       "subscribe": "MG"}),
])
def test_gclib_addresses(address: str, target: str, options: dict) -> None:
    assert gclib.parse_address(address) == (target, options)


def test_gclib_errors_carry_gclibs_messages() -> None:
    g = gclib.py()
    with pytest.raises(gclib.GclibError, match="connection to controller not established"):
        g.GCommand("TP")
    with pytest.raises(gclib.GclibError, match="a bad address was specified in open"):
        g.GOpen("--timeout")
    with pytest.raises(gclib.GclibError, match="device failed to open"):
        g.GOpen("127.0.0.1:1 -t 200")


def test_gcommand_refuses_what_has_its_own_call(server) -> None:
    g = gclib.py()
    g.GOpen(f"127.0.0.1:{server.port} --direct")
    try:
        with pytest.raises(gclib.GclibError, match="illegal command passed to command call"):
            g.GCommand("DL")
        assert g.GCommand("MG 1+1") == "2.0000"
        with pytest.raises(gclib.GclibError, match="function not supported"):
            g.GInterrupt()
    finally:
        g.GClose()
