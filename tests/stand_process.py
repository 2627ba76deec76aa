"""Helpers for tests that drive whole programs: ``hil emulate stand`` as a separate process,
``hil run`` against it over TCP and the remote CAN bus, and reading the controller after.

Everything binds 127.0.0.1, every wait is bounded, and every process started here is ended
by the caller's fixture.
"""

from __future__ import annotations

import os
import re
import select
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from drivers.galil import Galil, GalilError

SCENARIO = """\
name = "{name}"
seed = 1
actuator = "faulty"

[profile]
shape = "sine"
amplitude = 0.04
frequency = 0.25
motion = 0.0
load = 133.4
duration = {duration}

[safety]
{safety}

[stand.links]
galil = "{galil}"
daq = "can:remote:{bus}"

[stand.galil]
watchdog_ms = {watchdog_ms}

{stand}
"""


@dataclass
class EmulatedStand:
    """A running ``hil emulate stand``: its URLs and its process."""

    galil: str
    bus: str
    process: subprocess.Popen
    grpc: str = ""

    def close(self) -> None:
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=15)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(timeout=15)


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 that nothing holds now (for a pymavlink ``udpin:`` link)."""
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def read_lines(proc: subprocess.Popen, count: int, timeout: float) -> list[str]:
    """The first ``count`` lines a child prints on stdout, within ``timeout`` seconds."""
    assert proc.stdout is not None
    fd = proc.stdout.fileno()
    seen = b""
    deadline = time.monotonic() + timeout
    while seen.count(b"\n") < count:
        remaining = deadline - time.monotonic()
        if remaining <= 0 or not select.select([fd], [], [], remaining)[0]:
            break
        chunk = os.read(fd, 4096)
        if not chunk:
            break
        seen += chunk
    return seen.decode(errors="replace").splitlines()


def start_emulated_stand(*extra: str) -> EmulatedStand:
    """``hil emulate stand`` in its own process; with ``--grpc``, its NI-DAQmx gRPC address
    too (``EmulatedStand.grpc``)."""
    proc = subprocess.Popen([sys.executable, "-m", "hil.cli", "emulate", "stand", *extra],
                            stdout=subprocess.PIPE, start_new_session=True)
    lines = read_lines(proc, 3 if "--grpc" in extra else 2, 120.0)
    galil = re.search(r"(socket://\S+)", lines[0]) if lines else None
    bus = re.search(r"(ws://\S+)", lines[1]) if len(lines) > 1 else None
    grpc = re.search(r"gRPC service on (\S+)", lines[2]) if len(lines) > 2 else None
    if not galil or not bus or ("--grpc" in extra and not grpc):
        proc.kill()
        raise RuntimeError(f"hil emulate stand did not start: {lines!r}")
    return EmulatedStand(galil.group(1), bus.group(1), proc, grpc.group(1) if grpc else "")


#: Most of these tests are about how runs end, not whether a loaded machine kept time.
PATIENT = "late_fraction = 1.0"


def write_scenario(folder: Path, stand: EmulatedStand, name: str = "ends",
                   duration: float = 120.0, safety: str = PATIENT,
                   extra_stand: str = "", watchdog_ms: float = 1000.0) -> Path:
    """A sine scenario on ``stand``'s links. Its controller watchdog waits ``watchdog_ms``:
    a test about another end must not see the watchdog answer a loaded machine's stall."""
    path = folder / f"{name}.toml"
    path.write_text(SCENARIO.format(name=name, duration=duration, safety=safety,
                                    galil=stand.galil, bus=stand.bus, stand=extra_stand,
                                    watchdog_ms=watchdog_ms))
    return path


def start_run(scenario: Path, out: Path, script: Path | None = None,
              stand: EmulatedStand | None = None) -> subprocess.Popen:
    """``hil run SCENARIO --speed 1`` (or ``script`` given the same arguments).

    With ``stand``, the controller's heartbeat variable is cleared first, so that
    :func:`wait_for_heartbeat` waits for this run's loop, not the last one's.
    """
    if stand is not None:
        with Galil.open(stand.galil, timeout=2.0) as g:
            g.command("hb=-1")
    head = [str(script)] if script is not None else ["-m", "hil.cli"]
    return subprocess.Popen([sys.executable, *head, "run", str(scenario), "--speed", "1",
                             "--out", str(out)], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)


def wait_for_heartbeat(url: str, above: int = 100, timeout: float = 180.0,
                       proc: subprocess.Popen | None = None) -> None:
    """Until the bridge's loop has run ``above`` cycles (its heartbeat on the controller).

    With ``proc``, a bridge that has already ended is reported with its output at once.
    """
    deadline = time.monotonic() + timeout
    with Galil.open(url, timeout=2.0) as g:
        while time.monotonic() < deadline:
            if proc is not None and proc.poll() is not None:
                out = proc.stdout.read() if proc.stdout is not None else ""
                raise RuntimeError(f"the bridge ended (exit {proc.returncode}) before "
                                   f"{above} cycles: {out}")
            try:
                if g.number("MG hb") > above:
                    return
            except GalilError:
                pass  # not defined until the bridge has set the controller up
            time.sleep(0.1)
    raise TimeoutError(f"the bridge never ran {above} cycles on {url}")


def stand_state(url: str) -> dict[str, float]:
    """What a test asks the controller after a run: motors off (1) and load torque."""
    with Galil.open(url, timeout=2.0) as g:
        off = [float(v) for v in g.command("MG _MOA,_MOB,_MOC").split()]
        return {"off_A": off[0], "off_B": off[1], "off_C": off[2],
                "torque_C": g.number("MG _TTC")}


def wait_until_stopped(url: str, timeout: float = 10.0) -> dict[str, float]:
    """Poll until every motor reads off (or the time is up); the last state read."""
    deadline = time.monotonic() + timeout
    state = stand_state(url)
    while time.monotonic() < deadline and not all(state[f"off_{a}"] == 1 for a in "ABC"):
        time.sleep(0.02)
        state = stand_state(url)
    return state


class Leftovers:
    """What a stretch of tests leaves behind: processes this one started that still run
    (multiprocessing's resource tracker is the interpreter's own and excepted), and new
    temporary files. Take a snapshot, run the tests, then :meth:`check`."""

    def __init__(self) -> None:
        import tempfile

        import psutil

        self._me = psutil.Process()
        self._temp = Path(tempfile.gettempdir())
        self._files = {p.name for p in self._temp.iterdir()}
        self._known = {c.pid for c in self._me.children(recursive=True)}

    def processes(self) -> list:
        import psutil

        return [c for c in self._me.children(recursive=True) if c.pid not in self._known
                and c.is_running() and c.status() != psutil.STATUS_ZOMBIE
                and "multiprocessing.resource_tracker" not in " ".join(c.cmdline())]

    def check(self, grace: float = 15.0) -> None:
        deadline = time.monotonic() + grace
        while (extra := self.processes()) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not extra, [c.cmdline() for c in extra]
        left = {p.name for p in self._temp.iterdir()} - self._files
        assert not {n for n in left if n.startswith("tmp")}, left


def assert_stopped(state: dict[str, float]) -> None:
    assert state == {"off_A": 1.0, "off_B": 1.0, "off_C": 1.0, "torque_C": 0.0}, state


def send_tlog(port: int, path: Path, pause: float, stop=None) -> None:
    """Every message of the tlog ``path`` once, to UDP 127.0.0.1:``port``, ``pause`` seconds
    apart (a pymavlink sender, as a ground station relays a vehicle); ``stop``, an Event,
    ends it early."""
    from pymavlink import mavutil

    tx = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}")
    try:
        log = mavutil.mavlogfile(str(path))
        while (stop is None or not stop.is_set()) and (
                msg := log.recv_match(blocking=False)) is not None:
            tx.write(msg.get_msgbuf())
            time.sleep(pause)
    finally:
        tx.close()
