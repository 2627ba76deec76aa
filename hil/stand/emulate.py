"""``hil emulate …``: emulators served to outside clients until told to stop.

The whole stand (``stand``), its DAQ cards alone (``daq``, the stand held by an idle servo) or
a bare DMC-4030 (``galil``), each built by :class:`emulators.stand.EmulatedStand` or the
controller's own server, on the real-time clock. They serve until SIGINT, SIGTERM or SIGHUP —
or, with a lifeline, until the process that spawned them closes their stdin — and then close
every server.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import signal
import sys
import threading
from collections.abc import Callable

from drivers.clock import RealTimeClock
from hil.stand.stop import SIGNALS


def serve_until_stopped(close: Callable[[], None], lifeline: bool = False) -> int:
    """Serve until a stop signal (or the lifeline's EOF), then ``close``."""
    done = threading.Event()
    previous = {s: signal.signal(s, lambda *_: done.set()) for s in SIGNALS}
    if lifeline:
        def watch() -> None:
            while sys.stdin.buffer.read(4096):
                pass  # EOF: the parent's end of the pipe is closed
            done.set()

        threading.Thread(target=watch, name="lifeline", daemon=True).start()
    try:
        done.wait()  # a signal's handler or the lifeline sets it (signals interrupt the wait)
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        close()
    return 0


def galil(args: argparse.Namespace) -> int:
    """A DMC-4030 without a stand (its built-in axis model) on TCP/UDP and optionally a pty."""
    from emulators.galil import DMC4030, GalilServer, PtyServer
    from emulators.warm import warm_up

    warm_up()  # the compiled code loaded before the real-time clock starts
    ctl = DMC4030()
    host, _, port = args.listen.rpartition(":")
    server = GalilServer(ctl, host=host or "127.0.0.1", port=int(port or 0),
                         idle_timeout=args.idle_timeout, poll=True)
    print(f"DMC-4030 emulator on TCP/UDP {server.host}:{server.port} "
          f"(url socket://{server.host}:{server.port})", flush=True)
    pty = PtyServer(ctl, poll=True) if args.pty else None
    if pty is not None:
        print(f"RS-232 port on {pty.path}", flush=True)
    ctl.start_realtime(RealTimeClock())

    def close() -> None:
        for part in (ctl.stop_realtime, server.close, *([pty.close] if pty else [])):
            with contextlib.suppress(Exception):
                part()

    return serve_until_stopped(close)


def daq(args: argparse.Namespace) -> int:
    """Both NI-6259 cards on a CAN bus, sampling the stand (held by an idle DMC-4030 servo)."""
    from emulators.stand import EmulatedStand
    from emulators.warm import warm_up

    warm_up()
    remote = args.bus == "remote"
    stand = EmulatedStand(args.seed, galil=None, bus="virtual" if remote else args.bus,
                          channel=args.channel or "hil-daq",
                          remote=args.listen if remote else None, token=args.token)
    if remote:
        print(f"NI-6259 Dev1 and Dev2 on remote CAN bus {stand.bus_url}", flush=True)
    else:
        print(f"NI-6259 Dev1 and Dev2 on {args.bus} CAN channel {stand.channel}", flush=True)
    stand.start_realtime(RealTimeClock())
    close = _with_grpc(stand, args.grpc, "virtual" if remote else args.bus)
    return serve_until_stopped(close)


def _with_grpc(stand, address: str, bus: str) -> Callable[[], None]:
    """Serve the stand's cards to nidaqmx on ``address`` when asked.

    NI's gRPC Device Server protocol; the closer stops the service, then the stand.
    """
    if not address:
        return stand.close
    from drivers.ni6259.grpc_server import DaqmxGrpcServer
    from drivers.ni6259.system import CanDevices, open_bus

    host, _, port = address.rpartition(":")
    devices = CanDevices(open_bus(bus, stand.channel))
    server = DaqmxGrpcServer(devices, host or "127.0.0.1", int(port or 0))
    print(f"NI-DAQmx gRPC service on {server.address}", flush=True)

    def close() -> None:
        for part in (server.close, devices.close, stand.close):
            with contextlib.suppress(Exception):
                part()

    return close


def stand(args: argparse.Namespace) -> int:
    """The whole stand for outside clients: Galil on TCP/UDP, both cards on a remote CAN bus."""
    from emulators.plant import FaultSchedule
    from emulators.plant.scenarios import load_faults
    from emulators.stand import EmulatedStand
    from emulators.warm import warm_up

    try:
        if args.faults_json:
            faults = FaultSchedule.from_table(json.loads(args.faults_json))
        else:
            faults = load_faults(args.faults) if args.faults else FaultSchedule.empty()
    except (ValueError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    warm_up()  # the compiled code loaded before the real-time clock starts
    emulated = EmulatedStand(args.seed, faults, galil=args.listen,
                             idle_timeout=args.idle_timeout, remote=args.can_listen,
                             token=args.token, environment=args.environment)
    emulated.start_realtime(RealTimeClock(args.speed))
    print(f"Galil DMC-4030 on {emulated.galil_url} (UDP on the same port)", flush=True)
    print(f"NI-6259 Dev1 and Dev2 on remote CAN bus {emulated.bus_url}", flush=True)
    close = _with_grpc(emulated, args.grpc, "virtual")
    return serve_until_stopped(close, lifeline=args.lifeline)
