"""Putting a stand together: real links where given, emulators where ``emulated``.

Real links where the configuration gives addresses, emulators where it says ``emulated``. The only
module of the bridge that imports ``emulators``.

An emulated Galil is a DMC-4030 emulator serving TCP/UDP on 127.0.0.1 with the stand's
physics behind its axes; emulated DAQ cards sit on a virtual CAN bus (or behind a remote-bus
server). The bridge then talks to both through the same drivers it uses on real hardware.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable
from dataclasses import dataclass, field

from drivers.clock import Clock, LockstepClock, RealTimeClock
from drivers.galil import Galil
from drivers.ni6259 import DaqSystem
from hil.scenario.config import ConfigError, Scenario, parse_daq_link


class StandStartError(RuntimeError):
    """An emulated stand's own process did not come up."""


@dataclass
class Bench:
    """The assembled stand: drivers, the clock, and what must be closed afterwards."""

    galil: Galil
    daq: DaqSystem
    clock: Clock
    plant: object | None = None  # the emulated stand's physics, for tests and reports
    emulated: bool = False
    closers: list[Callable[[], None]] = field(default_factory=list)
    #: the emulator objects of an emulated stand (controller, galil_server, rack), by name
    emulators: dict[str, object] = field(default_factory=dict)

    def close(self) -> None:
        """Close every part, last opened first, whatever one of them raises."""
        for close in reversed(self.closers):
            with contextlib.suppress(Exception):  # closing goes on whatever one part says
                close()
        self.closers.clear()


def spawn_emulated_stand(scenario: Scenario, speed: float) -> tuple[str, str, Callable[[], None]]:
    """Run ``hil emulate stand`` in its own process for a real-time run.

    In real time the emulators must keep their own pace: in a process of their own they
    neither share the interpreter lock with the control loop (whose wake-ups are what the
    jitter figure measures) nor compete with it for one core. Returns the Galil URL, the CAN
    bus URL and a function that stops the process.

    The child holds the read end of a lifeline pipe (its stdin) and exits when it closes, so
    it dies with this process however this process dies (``kill -9`` included); the faults
    travel on its command line, so there is no temporary file to leave behind. A child that
    has not printed both URLs within ``[links] start_timeout`` seconds is killed and named.
    """
    import json
    import os
    import re
    import secrets
    import select
    import subprocess
    import sys
    import time

    timeout = scenario.stand.links.start_timeout
    proc = subprocess.Popen(
        [sys.executable, "-m", "hil.cli", "emulate", "stand", "--listen", "127.0.0.1:0",
         "--can-listen", "127.0.0.1:0", "--seed", str(scenario.seed), "--speed", str(speed),
         "--faults-json", json.dumps(scenario.faults), "--lifeline",
         "--environment", scenario.stand.links.environment,
         # only this bridge reaches its cards; "=" because a token may begin with "-"
         f"--token={secrets.token_urlsafe(16)}"],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE,
        start_new_session=True)  # a terminal's Ctrl-C reaches the bridge, not its stand
    assert proc.stdout is not None
    out = proc.stdout.fileno()  # raw reads: a buffered readline would hide lines from select
    seen = b""
    deadline = time.monotonic() + timeout
    while seen.count(b"\n") < 2:
        remaining = deadline - time.monotonic()
        if remaining <= 0 or not select.select([out], [], [], remaining)[0]:
            break
        chunk = os.read(out, 4096)
        if not chunk:
            break  # the child ended
        seen += chunk
    lines = seen.decode(errors="replace").splitlines()
    galil = re.search(r"(socket://\S+)", lines[0]) if lines else None
    bus = re.search(r"(ws://\S+)", lines[1]) if len(lines) > 1 else None
    if not galil or not bus:
        status = proc.poll()
        proc.kill()
        proc.wait(timeout=10)
        why = (f"exited with status {status}" if status is not None
               else f"did not come up within {timeout:g} s")
        raise StandStartError(f"the emulated stand (hil emulate stand) {why}; it printed "
                              f"{' '.join(lines)!r} ([links] start_timeout sets the wait)")

    def stop() -> None:
        with contextlib.suppress(OSError):
            assert proc.stdin is not None
            proc.stdin.close()  # the lifeline: the child stops its servers and exits
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=10)

    return galil.group(1), bus.group(1), stop


def assemble(scenario: Scenario, speed: float | None = None, one_core: bool = True) -> Bench:
    """Build the stand for ``scenario``; ``speed`` None = lockstep, else real time × speed.

    An emulated stand runs in this process in lockstep, and in a process of its own (see
    :func:`spawn_emulated_stand`) in real time. ``one_core`` puts a lockstep stand's threads
    on one core (:mod:`hil.stand.one_core`); a campaign, whose workers already keep every core
    busy with a stand each, turns it off.
    """
    links = scenario.stand.links
    galil_link, daq_link = links.galil, links.daq
    if "emulated" not in (galil_link, daq_link) and speed != 1.0:
        # lockstep and paced clocks drive emulators; real hardware keeps its own time, and a
        # loop racing ahead of it would stream a minute's setpoints in seconds
        raise ConfigError(f"{scenario.source}: a real Galil and DAQ run on the real-time "
                          "clock only: use --speed 1")
    if speed is not None and galil_link == "emulated" and daq_link == "emulated":
        galil_url, bus_url, stop = spawn_emulated_stand(scenario, speed)
        clock = RealTimeClock(speed)
        closers: list[Callable[[], None]] = [stop]
        daq = DaqSystem.open("can", bus="remote", url=bus_url)
        closers.append(daq.close)
        galil = Galil.open(galil_url, timeout=2.0)
        closers.append(galil.close)
        return Bench(galil, daq, clock, None, True, closers, {"process": stop})
    clock: Clock = LockstepClock() if speed is None else RealTimeClock(speed)
    closers = []
    plant = None
    parts: dict[str, object] = {}
    emulated = galil_link == "emulated" or daq_link == "emulated"
    if emulated:
        from emulators.stand import EmulatedStand

        if galil_link != "emulated" or daq_link != "emulated":
            raise ConfigError("emulate both the Galil and the DAQ or neither: the emulated "
                              "plant is what both of them measure")
        if speed is None and one_core:  # before the emulators start threads, which inherit it
            from hil.stand.one_core import pin

            closers.append(pin())  # undone last, when every emulator has stopped
        try:
            stand = EmulatedStand(scenario.seed, scenario.faults,
                                  environment=links.environment)
        except ValueError as exc:
            raise ConfigError(f"{scenario.source}: {exc}") from None
        stand.attach(clock)
        closers.append(stand.close)
        plant = stand.plant
        parts.update(stand=stand, controller=stand.controller,
                     galil_server=stand.galil_server, rack=stand.rack)
        galil_link = stand.galil_url
        daq = DaqSystem.open("can", bus="virtual", channel=stand.channel)
    else:
        daq = DaqSystem.open(**parse_daq_link(daq_link))
    closers.append(daq.close)
    try:
        galil = Galil.open(galil_link, timeout=2.0)
    except Exception:
        for close in reversed(closers):
            close()
        raise
    closers.append(galil.close)
    return Bench(galil, daq, clock, plant, emulated, closers, parts)
