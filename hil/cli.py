"""``hil``: the project's front door.

``hil demo`` runs the emulated FLEA stand with no arguments; ``hil run`` a scenario;
``hil report`` a recording; ``hil emulate`` serves emulators to outside clients; ``hil galil``
is a terminal for a Galil controller.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import time

from drivers.clock import RealTimeClock


def _serve_until_interrupted(*cleanups) -> int:
    """Keep emulators serving until Ctrl-C, then run each cleanup (in the order given)."""
    try:
        with contextlib.suppress(KeyboardInterrupt):  # Ctrl-C is the way to stop them
            while True:
                time.sleep(1.0)
    finally:
        for cleanup in cleanups:
            cleanup()
    return 0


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
    return _serve_until_interrupted(ctl.stop_realtime, server.close,
                                    *([pty.close] if pty is not None else []))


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
    return _serve_until_interrupted(rack.shutdown, controller.stop_realtime, bus.shutdown,
                                    *([server.close] if server is not None else []))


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


def _run_scenario(args: argparse.Namespace, name: str) -> int:
    from pathlib import Path

    from .config import ConfigError, load_scenario
    from .session import execute, parse_speed

    try:
        scenario = load_scenario(name)
        if getattr(args, "seed", None) is not None:
            scenario.seed = args.seed
        speed = parse_speed(args.speed)
    except (ConfigError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return execute(scenario, speed, Path(args.out), Path(args.json) if args.json else None)


def _demo(args: argparse.Namespace) -> int:
    return _run_scenario(args, "demo")


def _run(args: argparse.Namespace) -> int:
    name = args.scenario
    if name == "rtf":  # hil run rtf --load +50lb: the paper's three run-to-failure cases
        loads = {"+40lb": "rtf_p40lb", "+50lb": "rtf_p50lb", "-50lb": "rtf_m50lb"}
        if args.load not in loads:
            print(f"error: --load must be one of {sorted(loads)}", file=sys.stderr)
            return 2
        name = loads[args.load]
    return _run_scenario(args, name)


def _replay(args: argparse.Namespace) -> int:
    from pathlib import Path

    from drivers.mavlink import MavlinkSourceError

    from .replay import replay_scenario
    from .session import execute, parse_speed

    try:
        speed = parse_speed(args.speed)
        scenario, extra, report = replay_scenario(args.flight)
    except (MavlinkSourceError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"{args.flight}: {report['messages']} messages, {report['bad_data']} BAD_DATA, "
          f"{report['recovered_messages']} recovered"
          + "".join(f"\n  note: {n}" for n in report["notes"]))
    return execute(scenario, speed, Path(args.out), Path(args.json) if args.json else None,
                   extra_blocks=extra, extra_properties={"flight_log": report})


def _fly(args: argparse.Namespace) -> int:
    from pathlib import Path

    from drivers.mavlink import MavlinkSourceError

    from .replay import live_scenario
    from .session import execute

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    try:
        scenario, source = live_scenario(args.mavlink, out / "hil-fly.tlog", args.duration)
    except MavlinkSourceError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2

    def flight_blocks() -> list:
        log = source.result()
        return [log.state] if log.state is not None else []

    try:
        return execute(scenario, 1.0, out, Path(args.json) if args.json else None,
                       after_run=flight_blocks)
    finally:
        source.close()


def _report(args: argparse.Namespace) -> int:
    import json
    from pathlib import Path

    from .report import format_summary, write_report

    path = Path(args.recording)
    if not path.exists():
        print(f"error: no recording {path}", file=sys.stderr)
        return 2
    import logging

    logging.getLogger("nptdms").setLevel(logging.ERROR)  # damage is reported below, once
    try:
        summary = write_report(path, args.out or None)
    except Exception as exc:  # a damaged file gets a sentence, not a traceback
        print(f"error: cannot read {path}: {exc}", file=sys.stderr)
        return 2
    print(format_summary(summary), end="")
    print(f"report: {summary['png']}")
    if args.json:
        Path(args.json).write_text(json.dumps(summary, indent=2, default=float))
    return 0


def _emulate_stand(args: argparse.Namespace) -> int:
    """The whole stand for outside clients: Galil on TCP/UDP, both cards on a remote CAN bus."""
    from drivers.ni6259.system import open_bus
    from emulators.galil import DMC4030, GalilServer
    from emulators.ni6259 import flea_rack
    from emulators.ni6259.remote import RemoteBusServer
    from emulators.plant import FaultSchedule, Stand, load_parameters
    from emulators.plant.scenarios import load_faults

    faults = load_faults(args.faults) if args.faults else FaultSchedule.empty()
    stand = Stand(load_parameters(seed=args.seed), faults, seed=args.seed)
    controller = DMC4030(plant=stand)
    host, _, port = args.listen.rpartition(":")
    server = GalilServer(controller, host=host or "127.0.0.1", port=int(port or 0))
    can_host, _, can_port = args.can_listen.rpartition(":")
    bus_server = RemoteBusServer("hil-stand", can_host or "127.0.0.1", int(can_port or 0))
    bus = open_bus("virtual", "hil-stand")
    rack = flea_rack(stand, bus, seed=args.seed)
    clock = RealTimeClock(args.speed)
    controller.start_realtime(clock)
    rack.start_realtime()
    print(f"Galil DMC-4030 on {server.url} (UDP on the same port)", flush=True)
    print(f"NI-6259 Dev1 and Dev2 on remote CAN bus {bus_server.url}", flush=True)
    return _serve_until_interrupted(rack.shutdown, controller.stop_realtime, server.close,
                                    bus.shutdown, bus_server.close)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="hil", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="cmd", required=True)

    def run_options(p: argparse.ArgumentParser) -> None:
        p.add_argument("--speed", default="max",
                       help="max: lockstep, as fast as possible (default); 1: real time; "
                            "N: real time paced N times faster")
        p.add_argument("--out", default=".", help="folder for the recording and its report")
        p.add_argument("--json", default="", help="also write the results to this JSON file")

    demo = sub.add_parser("demo", help="the emulated FLEA stand: a jammed actuator run to its "
                                       "temperature limit, recorded and reported")
    run_options(demo)
    demo.set_defaults(func=_demo)

    run = sub.add_parser("run", help="run a scenario (a .toml file or a shipped name)")
    run.add_argument("scenario", help="SCENARIO.toml, or one of: demo, sine_60s, rtf_p40lb, "
                                      "rtf_p50lb, rtf_m50lb; or rtf with --load")
    run.add_argument("--load", default="", help="with rtf: +40lb, +50lb or -50lb")
    run.add_argument("--seed", type=int, default=None, help="override the scenario's seed")
    run_options(run)
    run.set_defaults(func=_run)

    replay = sub.add_parser("replay", help="drive the stand with a logged flight (.tlog or .bin)")
    replay.add_argument("flight", help="a MAVLink telemetry log (.tlog) or DataFlash log (.bin)")
    run_options(replay)
    replay.set_defaults(func=_replay)

    fly = sub.add_parser("fly", help="drive the stand live from a MAVLink link (real time)")
    fly.add_argument("--mavlink", default="udpin:127.0.0.1:14550",
                     help="pymavlink connection string (default udpin:127.0.0.1:14550)")
    fly.add_argument("--duration", type=float, default=600.0, help="seconds to fly")
    fly.add_argument("--out", default=".", help="folder for the recording, tlog and report")
    fly.add_argument("--json", default="", help="also write the results to this JSON file")
    fly.set_defaults(func=_fly)

    report = sub.add_parser("report", help="plots (PNG) and a summary of a recording")
    report.add_argument("recording", help="a .tdms file written by hil")
    report.add_argument("--out", default="", help="folder for the report (default: beside it)")
    report.add_argument("--json", default="", help="also write the summary to this JSON file")
    report.set_defaults(func=_report)

    emulate = sub.add_parser("emulate", help="run an emulator for outside clients")
    what = emulate.add_subparsers(dest="device", required=True)
    g = what.add_parser("galil", help="a DMC-4030 on TCP (and UDP) and optionally a pty")
    g.add_argument("--listen", default="127.0.0.1:0",
                   help="HOST:PORT to bind (default 127.0.0.1 and a free port)")
    g.add_argument("--pty", action="store_true", help="also serve the RS-232 port on a pty")
    g.set_defaults(func=_emulate_galil)

    st = what.add_parser("stand", help="the whole stand in real time: Galil on TCP, the DAQ on "
                                       "a remote CAN bus")
    st.add_argument("--listen", default="127.0.0.1:0", help="HOST:PORT for the Galil")
    st.add_argument("--can-listen", default="127.0.0.1:0", help="HOST:PORT for the CAN bus")
    st.add_argument("--faults", default="", help="a fault scenario (.toml or shipped name)")
    st.add_argument("--seed", type=int, default=0)
    st.add_argument("--speed", type=float, default=1.0, help="stand time per wall second")
    st.set_defaults(func=_emulate_stand)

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
