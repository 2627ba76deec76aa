"""``hil``: the project's front door.

``hil demo`` runs the emulated FLEA stand with no arguments; ``hil run`` a scenario;
``hil report`` a recording; ``hil diagnose`` and ``hil prognose`` reason over a recording;
``hil campaign`` runs the diagnosis campaigns; ``hil emulate`` serves emulators to outside
clients; ``hil galil`` is a terminal for a Galil controller.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import time
from pathlib import Path

#: where the live view listens unless told: this machine, a free port
VIEW_DEFAULT = "127.0.0.1:0"


def _warn_damage(path) -> None:
    """One line per segment of ``path`` that had to be left out when it was read."""
    from hil.records.recording import damage

    with contextlib.suppress(OSError):
        for line in damage(path):
            print(f"warning: {path}: {line}", file=sys.stderr)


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

    from hil.scenario.config import ConfigError, load_scenario
    from hil.stand.session import execute, parse_speed

    try:
        scenario = load_scenario(name, getattr(args, "environment", None) or None)
        if getattr(args, "seed", None) is not None:
            scenario.seed = args.seed
        speed = parse_speed(args.speed)
    except (ConfigError, ValueError) as exc:
        return _invalid(exc)
    try:
        return execute(scenario, speed, Path(args.out), Path(args.json) if args.json else None,
                       view=args.view)
    except ConfigError as exc:  # found while assembling the stand (links, clock)
        return _invalid(exc)


def _invalid(exc: Exception) -> int:
    """Exit status 2 with one ``error:`` line per problem (nothing was sent to a stand)."""
    for line in str(exc).splitlines():
        print(f"error: {line}", file=sys.stderr)
    return 2


def _view(args: argparse.Namespace) -> int:
    """``hil view RECORDING``: the view's server in this process until Ctrl-C."""
    from hil.records.recording import RecordingError
    from hil.view.server import main

    if not Path(args.recording).is_file():
        print(f"error: {args.recording}: no such recording", file=sys.stderr)
        return 2
    try:
        return main(["recording", args.recording, args.listen])
    except (RecordingError, OSError, ValueError) as exc:
        print(f"error: {args.recording}: {exc}", file=sys.stderr)
        return 2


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
    from hil.flight.replay import replay_scenario, report_lines
    from hil.scenario.config import ConfigError, set_environment
    from hil.stand.session import execute, parse_speed

    try:
        speed = parse_speed(args.speed)
        scenario, inputs = replay_scenario(args.flight, injections=args.faults or None)
        if args.environment:
            set_environment(scenario, args.environment)
    except ConfigError as exc:
        return _invalid(exc)
    except (MavlinkSourceError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print("\n".join(report_lines(inputs.results["flight_log"])))
    return execute(scenario, speed, Path(args.out), Path(args.json) if args.json else None,
                   inputs=inputs, view=args.view)


def _fly(args: argparse.Namespace) -> int:
    from pathlib import Path

    from drivers.mavlink import MavlinkSourceError
    from hil.flight.aircraft import AircraftAdapter
    from hil.flight.replay import live_scenario
    from hil.scenario.config import ConfigError
    from hil.stand.session import Inputs, execute

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    try:
        if not 0.1 <= args.quiet <= 60.0:
            raise ConfigError(f"--quiet {args.quiet:g}: between 0.1 and 60 s")
        scenario, source = live_scenario(args.mavlink, out / "hil-fly.tlog", args.duration,
                                         injections=args.faults or None, quiet=args.quiet)
    except ConfigError as exc:
        return _invalid(exc)
    except MavlinkSourceError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2

    def flight_blocks() -> list:
        """The flight as received, and the adapter's setpoints of it (flags included).

        A live flight plays exactly these, 0.5 s behind the vehicle.
        """
        log = source.result()
        if log.state is None:
            return []
        adapter = AircraftAdapter(scenario.profile.adapter.cfg, log.params)
        return [log.state, adapter.setpoints(log.state, scenario.control_rate)]

    try:
        return execute(scenario, 1.0, out, Path(args.json) if args.json else None,
                       inputs=Inputs(after_run=flight_blocks), view=args.view)
    finally:
        source.close()


def _report(args: argparse.Namespace) -> int:
    from pathlib import Path

    from hil.records import jsonout
    from hil.records.report import format_summary, write_report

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
    _warn_damage(path)
    print(format_summary(summary), end="")
    print(f"report: {summary['png']}")
    if args.json:
        Path(args.json).write_text(jsonout.dumps(summary, indent=2))
    return 0


def _diagnose(args: argparse.Namespace) -> int:
    import logging
    from pathlib import Path

    from hil.records import jsonout
    from hil.records.offline import diagnose_recording, fit_recordings

    logging.getLogger("nptdms").setLevel(logging.ERROR)
    paths = [Path(p) for p in args.recording]
    missing = [str(p) for p in paths if not p.exists()]
    if missing:
        print(f"error: no recording {', '.join(missing)}", file=sys.stderr)
        return 2
    try:
        if args.fit:
            out = fit_recordings(paths, Path(args.fit))
            print(f"nominal model fitted on {len(paths)} recording(s): {out}")
            return 0
        results = [diagnose_recording(p, args.model, args.nominal_model or None, args.tree,
                                      args.search) for p in paths]
        if args.fig9:
            from hil.records.estimates import write_fig9

            if len(paths) > 1:
                raise ValueError("--fig9 draws one recording")
            rms = write_fig9(paths[0], Path(args.fig9), args.model, args.nominal_model or None)
            print(f"Fig. 9 (estimated vs observed): {args.fig9}; residual RMS "
                  + ", ".join(f"{k} {v:.3g}" for k, v in rms.items()))
    except (ValueError, KeyError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    for p in paths:
        _warn_damage(p)
    for r in results:
        print(f"{r['recording']} (Model {r['model']}, {r['actuator']} actuator)")
        for e in r["events"]:
            if e["kind"] != "symbol":
                print(f"  t {e['t']:8.2f} s  {e['kind']:10s} {e['text']}")
    if args.json:
        Path(args.json).write_text(jsonout.dumps(results if len(results) > 1 else results[0],
                                                 indent=2))
    return 0


def _prognose(args: argparse.Namespace) -> int:
    import logging
    from pathlib import Path

    from hil.records import jsonout
    from hil.records.offline import prognose_recording
    from hil.records.prognosis_report import table_text, write_rtf_outputs

    logging.getLogger("nptdms").setLevel(logging.ERROR)
    path = Path(args.recording)
    if not path.exists():
        print(f"error: no recording {path}", file=sys.stderr)
        return 2
    try:
        preds, blocks, channel, threshold, failure = prognose_recording(
            path, args.fault, args.onset, args.threshold, args.interval)
    except (ValueError, KeyError, OSError) as exc:
        print(f"error: {exc}" if str(path) in str(exc) else f"error: cannot read {path}: {exc}",
              file=sys.stderr)
        return 2
    _warn_damage(path)
    out = Path(args.out) if args.out else path.parent
    out.mkdir(parents=True, exist_ok=True)
    table = write_rtf_outputs(preds, blocks, channel, threshold, out, path.stem,
                              failure_time=failure)
    if table is None:
        print(f"{path}: {len(preds)} predictions; the housing never reached {threshold:g} °C, "
              "so there is no end of life to score them against")
        payload = {"predictions": len(preds)}
    else:
        print(table_text(table, f"{path.stem} (Table 8)"))
        payload = table
    if args.json:
        Path(args.json).write_text(jsonout.dumps(payload, indent=2))
    return 0


def _campaign(args: argparse.Namespace) -> int:
    from pathlib import Path

    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

    from hil.campaigns import diagnosis as campaign
    from hil.records import jsonout

    if args.what == "fit":
        return _campaign_fit(args)
    if args.what == "prognosis":
        return _campaign_prognosis(args)
    counts = None
    if args.count:
        counts = {}
        for item in args.count:
            kind, _, n = item.partition("=")
            if kind not in campaign.MIX[args.model] or not n.isdigit():
                print(f"error: --count takes KIND=N with KIND one of "
                      f"{sorted(campaign.MIX[args.model])}", file=sys.stderr)
                return 2
            counts[kind] = int(n)
        counts = {k: counts.get(k, 0) for k in campaign.MIX[args.model]}
    flights = None
    if args.flights == "synthetic":
        flights = [("", 0.0)]
    elif args.flights:
        folder = Path(args.flights)
        logs = sorted(str(p) for p in folder.glob("*")
                      if p.suffix.lower() in (".tlog", ".bin", ".log", ".ulg"))
        flights, problems = campaign.flight_segments(logs)
        for line in problems:
            print(f"warning: left out: {line}", file=sys.stderr)
        if not flights:
            print(f"error: {folder}: no readable flight logs (.tlog, .bin, .log, .ulg) in it",
                  file=sys.stderr)
            return 2
        print(f"{len(flights)} flight segments of {campaign.FLIGHT_SECONDS:g} s from "
              f"{len(logs)} log(s)")
    specs = campaign.make_mix(args.model, args.seed, counts, args.scale, flights,
                              args.environment)
    try:
        executor = campaign.executor_for(args.scheduler or None, args.workers)
    except (RuntimeError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    start = time.perf_counter()
    with Progress("{task.description}", BarColumn(), MofNCompleteColumn(),
                  TimeElapsedColumn()) as progress:
        task = progress.add_task(f"Model {args.model} campaign", total=len(specs))
        with executor:
            results = campaign.run_campaign(specs, executor, args.nominal_model or None,
                                            lambda k, n: progress.update(task, completed=k))
    wall = time.perf_counter() - start
    s = campaign.score(results, args.model)
    s["wall_seconds"] = wall
    s["seed"] = args.seed
    stem = f"campaign-model{args.model}-seed{args.seed}" + ("-flights" if flights else "")
    paths = campaign.write_outputs(s, Path(args.out), stem)
    print(campaign.table_text(s))
    print(f"{len(specs)} scenarios in {wall:.0f} s; table {paths['csv']}, confusion {paths['png']}")
    if args.json:
        Path(args.json).write_text(jsonout.dumps({**s, "files": paths, "results": results},
                                                 indent=2))
    return 0


def _campaign_prognosis(args: argparse.Namespace) -> int:
    """``hil campaign prognosis``: the paper's three runs to failure, predicted.

    On ``--runs`` articles each, predicted all the way; how often the 90 % EOL band held the actual
    failure.
    """
    from pathlib import Path

    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

    from hil.campaigns import prognosis as pc
    from hil.campaigns.pool import campaign_pool
    from hil.records import jsonout

    if args.runs < 1:
        print("error: --runs must be at least 1", file=sys.stderr)
        return 2
    loads = None
    if args.load:
        try:
            loads = tuple(float(v.removesuffix("lb")) for v in args.load)
        except ValueError:
            loads = ()
        if not loads or any(v not in pc.PAPER_FAILURE_MIN for v in loads):
            print(f"error: --load takes the paper's loads: "
                  f"{', '.join(f'{v:+g}lb' for v in pc.PAPER_FAILURE_MIN)}", file=sys.stderr)
            return 2
    todo = pc.cases(args.runs, args.seed, loads, environment=args.environment)
    start = time.perf_counter()
    results = []
    with Progress("{task.description}", BarColumn(), MofNCompleteColumn(),
                  TimeElapsedColumn()) as progress, campaign_pool(args.workers) as pool:
        task = progress.add_task("runs to failure", total=len(todo))
        for r in pool.map(pc.run_case, todo):
            results.append(r)
            progress.advance(task)
    s = pc.summarise(results)
    s["wall_seconds"] = time.perf_counter() - start
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    s["fig11"] = str(out / f"prognosis-campaign-seed{args.seed}-fig11-temperature.png")
    pc.fig11(results, s["fig11"])
    print(pc.summary_text(s))
    print(f"Fig. 11 (temperature to failure): {s['fig11']}")
    print(f"{len(todo)} runs to failure (seeds {args.seed}–{args.seed + args.runs - 1}) in "
          f"{s['wall_seconds']:.0f} s")
    if args.json:
        Path(args.json).write_text(jsonout.dumps({**s, "results": results}, indent=2))
    return 0


def _campaign_fit(args: argparse.Namespace) -> int:
    """``hil campaign fit``: the nominal training set on the emulated stand, fitted."""
    from pathlib import Path

    from hil.campaigns import diagnosis as campaign
    from hil.campaigns.pool import campaign_pool
    from hil.online.diagnoser import model_name
    from hil.records import jsonout

    out = Path(args.out) / model_name(args.environment)
    if not 0.0 < args.scale <= 1.0:
        print("error: --scale must be in (0, 1] for fit", file=sys.stderr)
        return 2
    start = time.perf_counter()
    with campaign_pool(args.workers) as ex:
        path = campaign.fit_nominal(ex, out, args.scale, args.environment)
    print(f"nominal model fitted in {time.perf_counter() - start:.0f} s: {path}")
    if args.json:
        Path(args.json).write_text(jsonout.dumps({"nominal_model": str(path)}))
    return 0


def _emulate(what: str):
    """``hil emulate WHAT``, served by :mod:`hil.stand.emulate` (the CLI imports no emulator)."""
    def run(args: argparse.Namespace) -> int:
        from hil.stand import emulate

        return int(getattr(emulate, what)(args))

    return run


def build_parser() -> argparse.ArgumentParser:
    """The ``hil`` command line: every sub-command and its options."""
    parser = argparse.ArgumentParser(prog="hil", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="cmd", required=True)

    def view_option(p: argparse.ArgumentParser) -> None:
        p.add_argument("--view", nargs="?", const=VIEW_DEFAULT, default=None,
                       metavar="HOST:PORT",
                       help="serve the live view in a browser while the stand runs "
                            f"(default {VIEW_DEFAULT}: this machine, a free port; the URL is "
                            "printed); 0.0.0.0:PORT for the lab network")

    def run_options(p: argparse.ArgumentParser) -> None:
        p.add_argument("--speed", default="max",
                       help="max: lockstep, as fast as possible (default); 1: real time; "
                            "N: real time paced N times faster")
        p.add_argument("--out", default=".", help="folder for the recording and its report")
        p.add_argument("--json", default="", help="also write the results to this JSON file")
        p.add_argument("--environment", default="",
                       help="the emulated stand's surroundings: clean, realistic (vibration, "
                            "EMI, the room's temperature cycle, backlash), or a TOML file")
        view_option(p)

    demo = sub.add_parser("demo", help="the emulated FLEA stand: a jammed actuator run to its "
                                       "temperature limit, recorded and reported")
    run_options(demo)
    demo.set_defaults(func=_demo)

    run = sub.add_parser("run", help="run a scenario (a .toml file or a shipped name)")
    run.add_argument("scenario", help="SCENARIO.toml, or one of: demo, sine_60s, rtf_p40lb, "
                                      "rtf_p50lb, rtf_m50lb, example_jam, example_drift; or "
                                      "rtf with --load")
    run.add_argument("--load", default="", help="with rtf: +40lb, +50lb or -50lb")
    run.add_argument("--seed", type=int, default=None, help="override the scenario's seed")
    run_options(run)
    run.set_defaults(func=_run)

    replay = sub.add_parser("replay", help="drive the stand with a logged flight")
    replay.add_argument("flight", help="a flight log: MAVLink .tlog, DataFlash .bin or text "
                                       ".log, PX4 .ulg; or synthetic[:SEED[:SECONDS]]")
    replay.add_argument("--faults", default="", metavar="FILE|NAME",
                        help="inject faults and load switches from this file ([[fault]], "
                             "[[coupling]], [safety]); shipped: flight_jam")
    run_options(replay)
    replay.set_defaults(func=_replay)

    fly = sub.add_parser("fly", help="drive the stand live from a MAVLink link (real time)")
    fly.add_argument("--mavlink", default="udpin:127.0.0.1:14550",
                     help="pymavlink connection string (default udpin:127.0.0.1:14550)")
    fly.add_argument("--duration", type=float, default=600.0, help="seconds to fly")
    fly.add_argument("--quiet", type=float, default=2.0, metavar="SECONDS",
                     help="end the flight (safe stop, exit 1) when the link is quiet this long")
    fly.add_argument("--faults", default="", metavar="FILE|NAME",
                     help="inject faults and load switches from this file (as hil replay)")
    fly.add_argument("--out", default=".", help="folder for the recording, tlog and report")
    fly.add_argument("--json", default="", help="also write the results to this JSON file")
    view_option(fly)
    fly.set_defaults(func=_fly)

    view = sub.add_parser("view", help="show a recording in the browser as the live view "
                                       "showed its run, with a time slider")
    view.add_argument("recording", help="a .tdms file written by hil")
    view.add_argument("--listen", default=VIEW_DEFAULT, metavar="HOST:PORT",
                      help=f"where to serve it (default {VIEW_DEFAULT})")
    view.set_defaults(func=_view)

    report = sub.add_parser("report", help="plots (PNG) and a summary of a recording")
    report.add_argument("recording", help="a .tdms file written by hil")
    report.add_argument("--out", default="", help="folder for the report (default: beside it)")
    report.add_argument("--json", default="", help="also write the summary to this JSON file")
    report.set_defaults(func=_report)

    diag = sub.add_parser("diagnose", help="diagnose recordings offline (the online diagnoser "
                                           "fed from disk), or fit a nominal model with --fit")
    diag.add_argument("recording", nargs="+", help="one or more .tdms files written by hil")
    diag.add_argument("--model", type=int, choices=(1, 2), default=1,
                      help="1: position, load → current, temperature; 2: current, load → "
                           "position, temperature")
    diag.add_argument("--nominal-model", default="",
                      help="a nominal model (.json) from --fit; default: the shipped FLEA one")
    diag.add_argument("--fit", default="", metavar="OUT.json",
                      help="fit a nominal model on these (nominal) recordings and save it")
    diag.add_argument("--tree", choices=("lazy", "eager"), default="lazy",
                      help="the diagnoser tree: lazy (only the data's path, each feature "
                           "when the group needs it; default) or eager (the whole tree, "
                           "every feature computed first)")
    diag.add_argument("--search", choices=("best_first", "depth_first"), default="best_first",
                      help="how the eager tree is grown (default best_first: the largest "
                           "ambiguity group is split next)")
    diag.add_argument("--json", default="", help="also write the results to this JSON file")
    diag.add_argument("--fig9", default="", metavar="OUT.png",
                      help="also draw the paper's Fig. 9: the model's estimates against what "
                           "was measured")
    diag.set_defaults(func=_diagnose)

    prog = sub.add_parser("prognose", help="GP prognosis of a run-to-failure recording: the "
                                           "Table 8 metrics and the Fig. 11/12 plots")
    prog.add_argument("recording", help="a .tdms file written by hil")
    prog.add_argument("--fault", default="jam", help="the progressing fault (default jam)")
    prog.add_argument("--onset", type=float, default=40.0, help="onset temperature, °C")
    prog.add_argument("--threshold", type=float, default=None,
                      help="failure threshold, °C (default: 85 °C with its article spread "
                           "for a run to failure, else the run's temperature abort)")
    prog.add_argument("--interval", type=float, default=30.0, help="s between predictions")
    prog.add_argument("--out", default="", help="folder for the outputs (default: beside it)")
    prog.add_argument("--json", default="", help="also write the results to this JSON file")
    prog.set_defaults(func=_prognose)

    camp = sub.add_parser("campaign", help="diagnosis campaigns (the paper's Tables 5 and 7), "
                                           "prognosis campaigns and the nominal model's fit")
    camp.add_argument("what", choices=("diagnosis", "fit", "prognosis"),
                      help="diagnosis: run a campaign; fit: run the nominal training set and "
                           "write OUT/flea_nominal_model.json (the shipped one: --out hil/data); "
                           "prognosis: the three runs to failure on --runs articles each, and "
                           "how often the prognoser's 90 %% band held the actual failure")
    camp.add_argument("--runs", type=int, default=20,
                      help="prognosis: articles (seeds from --seed) per load (default 20)")
    camp.add_argument("--load", action="append", default=[], metavar="+50lb",
                      help="prognosis: only this load of the paper's three (repeat)")
    camp.add_argument("--model", type=int, choices=(1, 2), default=1,
                      help="1: the Table 5 mix (320 scenarios); 2: the Table 7 mix (200)")
    camp.add_argument("--seed", type=int, default=1, help="draws profiles, loads, magnitudes")
    camp.add_argument("--scale", type=float, default=1.0,
                      help="shrink every scenario count by this factor (at least one each); "
                           "for fit, take every 1/F-th training run")
    camp.add_argument("--count", action="append", default=[], metavar="KIND=N",
                      help="run this mix instead (repeat; kinds not named get 0)")
    camp.add_argument("--workers", type=int, default=None, help="local processes (default: CPUs)")
    camp.add_argument("--scheduler", default="",
                      help="tcp://HOST:PORT of a Dask scheduler (needs 'distributed')")
    camp.add_argument("--flights", default="", metavar="synthetic|DIR",
                      help="a flight campaign: the same faults injected while flights replay "
                           "(synthetic: 60 s seeded flights; DIR: its logs cut into 60 s "
                           "segments, in turn)")
    camp.add_argument("--nominal-model", default="", help="nominal model (.json)")
    camp.add_argument("--environment", default="clean",
                      help="the emulated stand's surroundings: clean, realistic, or a TOML file "
                           "with an [environment] table")
    camp.add_argument("--out", default=".", help="folder for the table, CSV and PNG")
    camp.add_argument("--json", default="", help="also write every result to this JSON file")
    camp.set_defaults(func=_campaign)

    emulate = sub.add_parser("emulate", help="run an emulator for outside clients")
    what = emulate.add_subparsers(dest="device", required=True)
    g = what.add_parser("galil", help="a DMC-4030 on TCP (and UDP) and optionally a pty")
    g.add_argument("--listen", default="127.0.0.1:0",
                   help="HOST:PORT to bind (default 127.0.0.1 and a free port)")
    g.add_argument("--pty", action="store_true", help="also serve the RS-232 port on a pty")
    g.add_argument("--idle-timeout", type=float, default=60.0,
                   help="s of silence after which a handle may be released (default 60)")
    g.set_defaults(func=_emulate("galil"))

    st = what.add_parser("stand", help="the whole stand in real time: Galil on TCP, the DAQ on "
                                       "a remote CAN bus")
    st.add_argument("--listen", default="127.0.0.1:0", help="HOST:PORT for the Galil")
    st.add_argument("--can-listen", default="127.0.0.1:0", help="HOST:PORT for the CAN bus")
    st.add_argument("--faults", default="", help="a fault scenario (.toml or shipped name)")
    st.add_argument("--faults-json", default="", help=argparse.SUPPRESS)  # from the bridge
    st.add_argument("--token", default="", help="serve the CAN websocket only at /TOKEN")
    st.add_argument("--idle-timeout", type=float, default=60.0,
                    help="s of silence after which a Galil handle may be released")
    st.add_argument("--lifeline", action="store_true",
                    help="exit when stdin closes (the bridge that spawned it has ended)")
    st.add_argument("--seed", type=int, default=0)
    st.add_argument("--environment", default="clean",
                    help="the stand's surroundings: clean, realistic, or a TOML file with an "
                         "[environment] table (vibration, EMI, ambient swing, backlash)")
    st.add_argument("--speed", type=float, default=1.0, help="stand time per wall second")
    st.add_argument("--grpc", default="", metavar="HOST:PORT",
                    help="also serve the cards to nidaqmx as NI's gRPC Device Server does")
    st.set_defaults(func=_emulate("stand"))

    d = what.add_parser("daq", help="both NI-6259 cards on a CAN bus, sampling the stand")
    d.add_argument("--bus", choices=("remote", "virtual", "socketcan"), default="remote",
                   help="remote: a WebSocket CAN server for other processes (default)")
    d.add_argument("--listen", default="127.0.0.1:0", help="HOST:PORT for --bus remote")
    d.add_argument("--channel", default="", help="CAN channel (socketcan: can0)")
    d.add_argument("--seed", type=int, default=0, help="article spread and sensor noise")
    d.add_argument("--token", default="", help="serve the CAN websocket only at /TOKEN")
    d.add_argument("--grpc", default="", metavar="HOST:PORT",
                   help="also serve the cards to nidaqmx as NI's gRPC Device Server does "
                        "(port 0: a free one)")
    d.set_defaults(func=_emulate("daq"))

    term = sub.add_parser("galil", help="send commands to a Galil and print the replies")
    term.add_argument("url", help="socket://HOST:PORT, a bare address, or a serial/pty path")
    term.add_argument("command", nargs="*", help="commands; an interactive prompt without")
    term.add_argument("--timeout", type=float, default=5.0)
    term.set_defaults(func=_galil_terminal)
    return parser


def _join_load(argv: list[str]) -> list[str]:
    """``--load -50lb`` as the paper's cases are written.

    argparse would take ``-50lb`` for an option, so it is joined to ``--load=-50lb`` first.
    """
    out: list[str] = []
    it = iter(argv)
    for arg in it:
        if arg == "--load":
            value = next(it, "")
            out.append(f"--load={value}")
        else:
            out.append(arg)
    return out


def main(argv: list[str] | None = None) -> int:
    """``hil``: parse the arguments and run the sub-command; returns the exit status."""
    argv = sys.argv[1:] if argv is None else argv
    args = build_parser().parse_args(_join_load(list(argv)))
    return int(args.func(args))


if __name__ == "__main__":
    sys.exit(main())
