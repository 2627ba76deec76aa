"""One run of a scenario as a user starts it: assemble, run, record, report, and answer.

Shared by ``hil demo`` and ``hil run``: a progress bar with a status line, a TDMS recording
and its PNG/text report in the working folder, an optional JSON file of the results, and the
exit status (non-zero when a safety trip ended the run, unless that trip is its planned end).
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, is_dataclass
from pathlib import Path

from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

from drivers.streams import Stream
from hil.online.ride_along import Reasoning
from hil.records import jsonout
from hil.records.collection import CollectionPolicy, PolicyRecorder
from hil.records.prognosis_report import flight_plot, housing_series, table_text, write_rtf_outputs
from hil.records.recording import Recorder
from hil.records.report import write_report
from hil.scenario.config import ConfigError, Scenario
from hil.stand.assembly import assemble
from hil.stand.injection import HostInjector
from hil.stand.runner import StandRun, tracking_error
from hil.stand.stop import EXIT_FAULT, EXIT_INVALID, EXIT_OPERATOR, StopGuard, StopRequested
from hil.view.feed import ViewFeed, ViewTap
from hil.view.model import ViewConfig


def parse_speed(text: str) -> float | None:
    """``max`` → None (lockstep, as fast as the CPU allows); ``1`` real time; ``N`` paced."""
    if text == "max":
        return None
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"--speed takes 1, a factor N, or max (not {text!r})") from None
    if value <= 0:
        raise ValueError("--speed must be positive")
    return value


def _properties(sc: Scenario) -> dict[str, object]:
    scales = sc.stand.scales
    profile = asdict(sc.profile) if is_dataclass(sc.profile) else {
        "shape": sc.profile.shape, "duration": sc.profile.duration}
    return {
        "scenario": sc.name,
        "scenario_source": sc.source,
        "seed": sc.seed,
        "actuator": sc.actuator,
        "profile": profile,
        "safety": asdict(sc.safety),
        "faults": sc.faults,
        # on real links the sensor faults are in the host's data path, not in the sensors
        "faults_injected_in": ("host data path" if sc.faults and not sc.stand.links.emulated
                               else "plant"),
        "stand": sc.stand.as_dict(),
        "config": {"counts_per_metre": scales.counts_per_metre,
                   "load_cell_volts_per_newton": scales.load_cell_volts_per_newton,
                   "temperature_abort": sc.safety.temperature_abort,
                   "test_axis": sc.stand.axes.of(sc.actuator)},
    }


@dataclass
class Inputs:
    """What a run's source adds to its recording and results.

    Beside the stand's own; a flight: the aircraft state, the adapter's setpoints, its bound events,
    its read report.
    """

    blocks: list = field(default_factory=list)  # recorded before the run starts
    properties: dict = field(default_factory=dict)  # the recording's file properties
    events: list[tuple[float, str, str]] = field(default_factory=list)  # (t, kind, text)
    results: dict = field(default_factory=dict)  # added to the JSON answer
    after_run: Callable[[], list] | None = None  # blocks known only at the end


def execute(sc: Scenario, speed: float | None, out_dir: Path, json_path: Path | None = None,
            console: Console | None = None, inputs: Inputs | None = None,
            view: str | None = None) -> int:
    """Run ``sc`` and answer with the exit status of :mod:`hil.stand.stop`.

    Whatever happens; ``view`` (HOST:PORT) serves the live view there while it runs.
    """
    console = console or Console()
    with StopGuard(say=lambda text: console.print(f"[yellow]{text}[/]")) as guard:
        try:
            return _execute(sc, speed, out_dir, json_path, console, inputs or Inputs(), guard,
                            view)
        except StopRequested as stop:  # before the stand was armed, or after it was safe
            console.print(f"[red]operator[/]: {stop}")
            return EXIT_OPERATOR
        except ConfigError as exc:  # found before anything moved: say so, exit 2
            for line in str(exc).splitlines():
                print(f"error: {line}", file=sys.stderr)
            return EXIT_INVALID


def _execute(sc: Scenario, speed: float | None, out_dir: Path, json_path: Path | None,
             console: Console, inputs: Inputs, guard: StopGuard, view: str | None) -> int:
    tdms = out_dir / f"hil-{sc.name}.tdms"
    clock = "lockstep (as fast as the CPU allows)" if speed is None else f"real time ×{speed:g}"
    console.print(f"[bold]{sc.name}[/]: {sc.profile.shape} profile, {sc.profile.duration:g} s, "
                  f"{sc.actuator} actuator, {clock}; recording {tdms}")
    injector = None
    if sc.faults and not sc.stand.links.emulated:
        try:  # real links: the plant is real, sensor faults go into the host's data path
            injector = HostInjector.from_scenario(sc.faults, sc.stand)
        except (ValueError, KeyError) as exc:
            raise ConfigError(f"{sc.source}: {exc}") from None
    try:
        bench = assemble(sc, speed)
    except ConfigError:
        raise  # invalid input: the caller says so, exit 2
    except Exception as exc:  # a link that does not answer, a stand that does not start
        console.print(f"[red]fault[/]: the stand could not be reached: "
                      f"{type(exc).__name__}: {exc}")
        return EXIT_FAULT
    recorder = None
    try:
        try:
            out_dir.mkdir(parents=True, exist_ok=True)
            policy = CollectionPolicy.from_stand(sc.stand)
            recorder = PolicyRecorder(
                Recorder(tdms, {**_properties(sc), **inputs.properties,
                                "collection_policy": policy.describe()},
                         min_free_mb=sc.stand.recording.min_free_mb,
                         realtime=bench.clock.realtime),
                policy, sc.actuator)
            for block in inputs.blocks:  # the flight's own streams, beside the stand's
                recorder.add(block)
            for t, kind, text in inputs.events:
                recorder.event(t, kind, text)
        except Exception as exc:  # nothing has moved; say why in one line
            console.print(f"[red]fault[/]: the recording could not start: {exc}")
            return EXIT_FAULT
        if view is not None:
            try:
                feed = ViewFeed(view, ViewConfig.of(sc.stand, sc.actuator, sc.safety,
                                                    title=sc.name),
                                lambda: guard.request("the live view's stop button"))
            except Exception as exc:  # nothing has moved; the run needs its view if asked
                recorder.close({"end": "not started", "reason": f"live view: {exc}"})
                console.print(f"[red]fault[/]: the live view could not start: {exc}")
                return EXIT_FAULT
            console.print(f"live view on [bold]{feed.url}[/]")
            recorder = ViewTap(recorder, feed)
        progress = Progress(TextColumn("{task.description}"), BarColumn(),
                            TimeElapsedColumn(), TextColumn("{task.fields[line]}"),
                            console=console, transient=False)
        with progress:
            task = progress.add_task("stand time", total=sc.profile.duration, line="")

            def status(s: dict) -> None:
                temps = " ".join(f"{k[11:]} {v:.1f}°C" for k, v in s["housings"].items())
                amps = ("" if s["currents"] is None
                        else " ".join(f"{i:.2f}" for i in s["currents"]))
                progress.update(task, completed=s["t"],
                                line=f"t {s['t']:7.1f} s  F {s['force']:7.1f} N  {temps}  "
                                     f"I {amps} A  {reasoning.status()}")

            reasoning = Reasoning(sc, recorder, progress.console.print, speed is None)
            run = StandRun(sc, bench, recorder, status)
            run.injector = injector
            run.keep_blocks = True
            run.on_block = reasoning
            with guard.arming():  # from here to the recording's close a signal only asks
                try:
                    result = run.run(guard)  # every end has gone through the safe stop
                finally:
                    bench.close()
                try:
                    _conclude(sc, run, result, reasoning, recorder, tdms, out_dir, json_path,
                              console, inputs)
                except Exception as exc:  # the stand is stopped; say what was lost
                    console.print(f"[red]fault[/]: after the stand stopped, "
                                  f"{type(exc).__name__}: {exc}")
                    return result.exit_code or EXIT_FAULT
                return result.exit_code
    finally:
        bench.close()  # also when the run never started (a second close does nothing)
        if isinstance(recorder, ViewTap):
            recorder.close_view()


def _conclude(sc: Scenario, run: StandRun, result, reasoning: Reasoning, recorder: Recorder,
              tdms: Path, out_dir: Path, json_path: Path | None, console: Console,
              inputs: Inputs) -> None:
    """Close the recording, report, and answer on the console (the stand is stopped)."""
    style = "green" if result.exit_code == 0 else "red"
    console.print(f"[{style}]{result.end}[/]: {result.reason} at t = {result.t_end:.1f} s "
                  f"({result.wall_seconds:.1f} s wall; exit status {result.exit_code})")
    if result.degraded:
        console.print(f"[yellow]degraded[/]: {result.degraded}; the results below are not "
                      "those of a run that kept real time")
    reasoning.finish(cut_short=result.exit_code != 0)
    for block in (inputs.after_run() if inputs.after_run else []):  # streams known only at the end
        recorder.add(block)
    recorder.close({"end": result.end, "reason": result.reason,
                    "exit_code": result.exit_code, "degraded": result.degraded})
    counts_per_m = sc.stand.scales.counts_per_metre
    if run.blocks.get(Stream.DATA_RECORD) and run.blocks.get(Stream.SETPOINTS):
        axes = sc.stand.axes
        driven = [(0.0, axes.of(sc.actuator))] + [(t, axes.of(a)) for t, a in sc.coupling]
        result.tracking_rms_m, result.tracking_max_m = tracking_error(run.blocks, driven,
                                                                      counts_per_m)
    report = write_report(tdms, out_dir)
    console.print(f"tracking error RMS {_figure(result.tracking_rms_m * 1e3, '.2f', ' mm')}, "
                  f"max {_figure(result.tracking_max_m * 1e3, '.2f', ' mm')}; force error RMS "
                  f"{_figure(result.force_rms_n, '.1f', ' N')}, peak "
                  f"{_figure(result.force_peak_fraction * 100, '.0f', ' %')} of the setpoint; "
                  f"peak current {result.peak_current:.2f} A")
    if result.loop_jitter_ms:
        console.print("loop lateness " + ", ".join(f"{k} {v:.2f} ms"
                                                   for k, v in result.loop_jitter_ms.items()))
    console.print(f"report: {report['png']} and {report['text']}")
    for line in reasoning.summary():
        console.print(line)
    prognosis = reasoning.prognosis_dict()
    if "flight" in sc.profile.shape and reasoning.prognosis.predictions:
        path = out_dir / f"hil-{sc.name}-fig16-flight-prognosis.png"
        flight_plot(reasoning.prognosis.predictions,
                    housing_series(run.blocks.get(Stream.DAQ_LOW, []),
                                   f"tc_housing_{sc.actuator}"),
                    reasoning.config.onset, sc.safety.temperature_abort, path)
        prognosis["fig16"] = str(path)
        console.print(f"flight prognosis: {path}")
    rtf = sc.safety.failure_is_end or sc.safety.temperature_is_end
    if rtf and reasoning.prognosis.predictions:
        table = write_rtf_outputs(reasoning.prognosis.predictions,
                                  run.blocks.get(Stream.DAQ_LOW, []), f"tc_housing_{sc.actuator}",
                                  reasoning.config.threshold, out_dir, f"hil-{sc.name}",
                                  failure_time=result.failure_time)
        if table is not None:
            console.print(table_text(table, f"prognosis of {sc.name} (Table 8)"))
            prognosis["table8"] = table
    if json_path is not None:
        payload = {"result": result.as_dict(), "report": report,
                   "diagnosis": reasoning.diagnosis_dict(), "prognosis": prognosis,
                   **inputs.results}
        json_path.write_text(jsonout.dumps(payload, indent=2))


def _figure(value: float, spec: str, unit: str) -> str:
    """A run's figure, or "n/a" where the run gave nothing to compute it from.

    A run shorter than the tracking's settling, a run with no load.
    """
    return f"{value:{spec}}{unit}" if value == value and abs(value) != float("inf") else "n/a"
