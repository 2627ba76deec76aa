"""``hil``: the project's front door.

This first cut carries the Galil commands and a demo of the emulated controller; ``run``,
``report`` and the full stand demo arrive with the bridge issue.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import time

from drivers.clock import RealTimeClock


def _emulate_galil(args: argparse.Namespace) -> int:
    from emulators.galil import DMC4030, GalilServer, PtyServer

    ctl = DMC4030()
    host, _, port = args.listen.rpartition(":")
    server = GalilServer(ctl, host=host or "127.0.0.1", port=int(port or 0))
    print(f"DMC-4030 emulator on TCP/UDP {server.host}:{server.port} "
          f"(url socket://{server.host}:{server.port})", flush=True)
    pty = None
    if args.pty:
        pty = PtyServer(ctl)
        print(f"RS-232 port on {pty.path}", flush=True)
    ctl.start_realtime(RealTimeClock())
    try:
        with contextlib.suppress(KeyboardInterrupt):  # Ctrl-C is the way to stop it
            while True:
                time.sleep(1.0)
    finally:
        ctl.stop_realtime()
        server.close()
        if pty is not None:
            pty.close()
    return 0


def _emulate_daq(args: argparse.Namespace) -> int:
    """Both NI-6259 cards on a CAN bus, sampling the stand (held by an idle DMC-4030 servo)."""
    from drivers.ni6259.system import open_bus
    from emulators.galil import DMC4030
    from emulators.ni6259 import flea_rack
    from emulators.plant import flea_stand

    stand = flea_stand(seed=args.seed)
    controller = DMC4030(plant=stand)
    channel = "hil-daq"
    server = None
    if args.bus == "remote":
        from emulators.ni6259.remote import RemoteBusServer

        host, _, port = args.listen.rpartition(":")
        server = RemoteBusServer(channel, host or "127.0.0.1", int(port or 0))
        print(f"NI-6259 Dev1 and Dev2 on remote CAN bus {server.url}", flush=True)
    bus = open_bus("virtual" if args.bus == "remote" else args.bus, args.channel or channel)
    rack = flea_rack(stand, bus, seed=args.seed)
    if args.bus != "remote":
        print(f"NI-6259 Dev1 and Dev2 on {args.bus} CAN channel {args.channel or channel}",
              flush=True)
    controller.start_realtime(RealTimeClock())
    rack.start_realtime()
    try:
        with contextlib.suppress(KeyboardInterrupt):
            while True:
                time.sleep(1.0)
    finally:
        rack.shutdown()
        controller.stop_realtime()
        bus.shutdown()
        if server is not None:
            server.close()
    return 0


def _galil_terminal(args: argparse.Namespace) -> int:
    from drivers.galil import Galil, GalilError

    try:
        galil = Galil.open(args.url, timeout=args.timeout)
    except GalilError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    status = 0
    with galil:
        commands = args.command or None

        def run(text: str) -> None:
            nonlocal status
            try:
                reply = galil.command(text)
                print(reply if reply else ":")
            except GalilError as exc:
                print(f"? {exc}", file=sys.stderr)
                status = 1

        if commands:
            for text in commands:
                run(text)
        else:
            while True:
                try:
                    text = input(": ")
                except EOFError:
                    break
                if text.strip():
                    run(text.strip())
    return status


def _demo(args: argparse.Namespace) -> int:
    from .demo import main as demo_main

    return demo_main()


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="hil", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="cmd", required=True)

    demo = sub.add_parser("demo", help="the emulated stand in lockstep (what exists so far)")
    demo.set_defaults(func=_demo)

    emulate = sub.add_parser("emulate", help="run an emulator for outside clients")
    what = emulate.add_subparsers(dest="device", required=True)
    g = what.add_parser("galil", help="a DMC-4030 on TCP (and UDP) and optionally a pty")
    g.add_argument("--listen", default="127.0.0.1:0",
                   help="HOST:PORT to bind (default 127.0.0.1 and a free port)")
    g.add_argument("--pty", action="store_true", help="also serve the RS-232 port on a pty")
    g.set_defaults(func=_emulate_galil)

    d = what.add_parser("daq", help="both NI-6259 cards on a CAN bus, sampling the stand")
    d.add_argument("--bus", choices=("remote", "virtual", "socketcan"), default="remote",
                   help="remote: a WebSocket CAN server for other processes (default)")
    d.add_argument("--listen", default="127.0.0.1:0", help="HOST:PORT for --bus remote")
    d.add_argument("--channel", default="", help="CAN channel (socketcan: can0)")
    d.add_argument("--seed", type=int, default=0, help="article spread and sensor noise")
    d.set_defaults(func=_emulate_daq)

    term = sub.add_parser("galil", help="send commands to a Galil and print the replies")
    term.add_argument("url", help="socket://HOST:PORT, a bare address, or a serial/pty path")
    term.add_argument("command", nargs="*", help="commands; an interactive prompt without")
    term.add_argument("--timeout", type=float, default=5.0)
    term.set_defaults(func=_galil_terminal)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return int(args.func(args))


if __name__ == "__main__":
    sys.exit(main())
