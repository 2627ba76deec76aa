"""The bridge end to end: lockstep runs, the recording and its replay, safety trips, real time."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from hil.records.recording import Recorder, read_blocks, read_events
from hil.scenario.config import SafetyLimits, load_scenario, scenario_from_dict
from hil.stand.assembly import assemble
from hil.stand.runner import StandRun, tracking_error


def run_scenario(sc, tmp_path, speed=None, status=None):
    bench = assemble(sc, speed)
    recorder = Recorder(tmp_path / f"{sc.name}.tdms", {"scenario": sc.name})
    run = StandRun(sc, bench, recorder, status)
    run.keep_blocks = True
    try:
        result = run.run()
    finally:
        bench.close()
        recorder.close()
    return run, result, bench


def test_sixty_seconds_of_sine_under_load(tmp_path) -> None:
    sc = load_scenario("sine_60s")
    run, result, _ = run_scenario(sc, tmp_path)
    assert result.end == "complete" and result.exit_code == 0
    # every stream, exactly: 60 s at 1 kHz, 20 kHz, 512 records/s, 100 setpoints/s
    assert result.samples == {"daq_low": 60_000, "daq_high": 1_200_000, "galil.dr": 30_720}
    assert sum(b.n_samples for b in run.blocks["setpoints"]) == 6_000
    rms, worst = tracking_error(run.blocks, "B", 2.0e6)
    assert rms < 1.5e-3 and worst < 2.5e-3  # PT lag at the sine's 63 mm/s peak speed
    assert result.force_rms_n < 30.0  # the force loop holds 133 N within this
    # the recording replayed through the stream interface equals the live blocks
    replay = read_blocks(tmp_path / "sine_60s.tdms")
    assert replay.keys() == run.blocks.keys()
    for stream, live in run.blocks.items():
        assert len(replay[stream]) == len(live)
        assert all(a.same_as(b) for a, b in zip(live, replay[stream], strict=True))


def short(name: str, duration: float, **safety) -> object:
    sc = load_scenario(name)
    sc.profile = replace(sc.profile, duration=duration)
    sc.safety = replace(sc.safety, **safety)
    return sc


def test_over_temperature_trips(tmp_path) -> None:
    sc = short("demo", 120.0, temperature_abort=27.0, temperature_is_end=False)
    _, result, bench = run_scenario(sc, tmp_path)
    assert result.end == "temperature" and result.exit_code == 1
    assert "housing_faulty" in result.reason
    assert bench.emulators["controller"].axes[1].motor_off  # MO after AB
    events = read_events(tmp_path / "demo.tdms")
    assert any(kind == "safety.temperature" for _, kind, _ in events)


def test_a_planned_temperature_end(tmp_path) -> None:
    sc = short("demo", 120.0, temperature_abort=27.0, temperature_is_end=True,
               failure_is_end=False)
    _, result, _ = run_scenario(sc, tmp_path)
    assert result.end == "temperature" and result.exit_code == 0


def test_a_run_to_failure_ends_at_the_failure(tmp_path) -> None:
    """The demo runs to the motor's failure: a winding that gives out 20 s in (a motor
    failure fault, standing in for the jam's hour of heating) leaves an axis that no longer
    follows; the controller's off-on-error stops it and that is the run's planned end, with
    its time recorded as the failure time."""
    sc = short("demo", 120.0)
    assert sc.safety.failure_is_end
    sc.faults = [*sc.faults, {"kind": "motor_failure", "actuator": "faulty", "onset": 20.0,
                              "magnitude": 1.0}]
    _, result, bench = run_scenario(sc, tmp_path)
    assert result.end == "failure" and result.exit_code == 0, result.reason
    assert 20.0 < result.t_end < 40.0  # within a stroke of the failure (cooldown from 30 s)
    assert result.failure_time is not None
    assert result.peak_current <= 6.0
    assert bench.emulators["controller"].axes[1].motor_off
    events = read_events(tmp_path / "demo.tdms")
    assert any(kind == "safety.failure" for _, kind, _ in events)


def test_over_current_trips(tmp_path) -> None:
    sc = short("sine_60s", 20.0, current_limit=1.0)
    _, result, bench = run_scenario(sc, tmp_path)
    assert result.end == "current" and result.exit_code == 1
    controller = bench.emulators["controller"]
    assert all(a.motor_off for a in controller.axes)
    assert any(k == "safety.current" for _, k, _ in read_events(tmp_path / "sine_60s.tdms"))


@pytest.mark.parametrize("how", ["connection", "controller"])
def test_killed_galil_link_trips(tmp_path, how: str) -> None:
    """The TCP connection dies (the bridge reconnects to stop the axes) or the whole
    controller goes away (the bridge can only record why it stopped)."""
    import socket

    sc = short("sine_60s", 20.0)
    killed = {}

    def status(s: dict) -> None:
        if s["t"] >= 2.0 and not killed:
            killed["t"] = s["t"]
            server = bench_holder["bench"].emulators["galil_server"]
            if how == "controller":
                server.close()
            else:
                for handle in list(server._connections.values()):
                    handle.sock.shutdown(socket.SHUT_RDWR)

    bench_holder: dict = {}
    bench = assemble(sc)
    bench_holder["bench"] = bench
    recorder = Recorder(tmp_path / "killed.tdms", {"scenario": sc.name})
    try:
        result = StandRun(sc, bench, recorder, status).run()
    finally:
        bench.close()
        recorder.close()
    assert result.end == "link"
    assert result.exit_code == (1 if how == "connection" else 5)  # 5: the stop unconfirmed
    assert "lost" in result.reason
    events = read_events(tmp_path / "killed.tdms")
    assert any(k == "safety.link" for _, k, _ in events)
    controller = bench.emulators["controller"]
    if how == "connection":
        assert all(a.motor_off for a in controller.axes)  # AB and MO got through
        assert controller.axes[1].stop_code == 7  # the moving test axis was aborted
    else:  # the truth: the controller's own protection, set up before the run, holds it
        assert "could not be stopped from here" in result.reason
        assert "what holds the stand now: OE 1 on every axis" in result.reason


def test_travel_limit_trips(tmp_path) -> None:
    sc = short("sine_60s", 10.0, travel_limit=0.03)
    _, result, _ = run_scenario(sc, tmp_path)
    assert result.end == "travel" and result.exit_code == 1


def test_real_time_twenty_seconds(tmp_path) -> None:
    sc = short("sine_60s", 20.0)
    # the controller's watchdog has tests of its own; on a shared CI machine one stall of the
    # test process past 100 ms fired it and ended this run about the cards (stop code 7)
    # ... and the position-error limit too: off-on-error has its own tests, and a loaded
    # two-core machine (another pytest worker beside this one) once held the setpoints back
    # long enough for the 8 mm ER to turn a motor off
    # ... and the machine stalling for about a second (seen in full suites on the CI kind, with
    # no CPU hog to blame): the stall trip's 1 s and the watchdog's 1 s fired on it. The
    # cards' own gaps and overflows below are what this test is about.
    sc.stand = replace(sc.stand, galil=replace(sc.stand.galil, watchdog_ms=3000.0,
                                               error_limit=200_000))
    sc.safety = replace(sc.safety, stall_timeout=3.0)
    run, result, _ = run_scenario(sc, tmp_path, speed=1.0)
    assert result.end == "complete", result.reason
    for task in run.tasks:
        assert task.in_stream.gaps == 0 and task.in_stream.card_overflows == 0
    low = sum(b.n_samples for b in run.blocks["daq_low"])
    assert low >= 19_000  # what the cards delivered up to the last read
    assert set(result.loop_jitter_ms) == {"p50", "p99", "max"}
    assert np.isfinite(result.loop_jitter_ms["p99"])


def test_bad_scenarios_are_named() -> None:
    from hil.scenario.config import ConfigError

    with pytest.raises(ConfigError, match=r"x\.toml: profile\.speed: unknown key"):
        scenario_from_dict({"profile": {"shape": "sine", "speed": 3, "duration": 9.0}},
                           "x.toml")
    with pytest.raises(ConfigError, match=r"x\.toml: profile\.shape: 'zigzag'"):
        scenario_from_dict({"profile": {"shape": "zigzag", "duration": 9.0}}, "x.toml")
    with pytest.raises(ConfigError, match="no scenario"):
        load_scenario("nope")
    assert SafetyLimits().current_limit == 6.0


def test_real_hardware_is_refused_a_lockstep_or_paced_clock(tmp_path, capsys) -> None:
    """A loop racing ahead of a real stand would stream its setpoints at CPU speed."""
    from hil.cli import main
    from hil.scenario.config import ConfigError

    scenario = tmp_path / "lab.toml"
    scenario.write_text('[profile]\nshape = "sine"\nduration = 5.0\n'
                        '[stand.links]\ngalil = "socket://127.0.0.1:1"\n'
                        'daq = "can:socketcan:can0"\n')
    sc = load_scenario(str(scenario))
    for speed in (None, 4.0):
        with pytest.raises(ConfigError, match="--speed 1"):
            assemble(sc, speed)  # refused before any link is opened
    assert main(["run", str(scenario), "--out", str(tmp_path)]) == 2
    assert "real-time clock only: use --speed 1" in capsys.readouterr().err


def test_report_of_a_damaged_recording_is_a_clear_error(tmp_path, capsys) -> None:
    from hil.cli import main

    broken = tmp_path / "broken.tdms"
    broken.write_bytes(b"TDSm" + bytes(200))
    assert main(["report", str(broken)]) == 2
    assert "cannot read" in capsys.readouterr().err


def test_a_killed_run_keeps_its_recording_up_to_the_cut(tmp_path) -> None:
    import logging

    logging.getLogger("nptdms").setLevel(logging.ERROR)
    sc = short("sine_60s", 8.0)
    run, _, _ = run_scenario(sc, tmp_path)
    path = tmp_path / "sine_60s.tdms"
    data = path.read_bytes()
    cut = tmp_path / "cut.tdms"
    cut.write_bytes(data[: int(len(data) * 0.6)])  # what a kill mid-write leaves
    kept = read_blocks(cut)
    for stream, blocks in kept.items():
        live = run.blocks[stream]
        assert 0 < len(blocks) < len(live)
        assert all(a.same_as(b) for a, b in zip(blocks, live, strict=False))


def test_coupling_switches_between_test_actuators(tmp_path) -> None:
    from drivers.streams import concatenate

    sc = short("sine_60s", 8.0)
    sc.coupling = [(4.0, "nominal")]
    run, result, bench = run_scenario(sc, tmp_path)
    assert result.end == "complete"
    rec = concatenate(run.blocks["galil.dr"])
    t = rec.times()
    a = rec.column("A.motor_position") / 2.0e6
    b = rec.column("B.motor_position") / 2.0e6
    assert np.ptp(b[t < 4.0]) > 0.06 and np.ptp(a[t < 4.0]) < 0.002  # the faulty one first
    assert np.ptp(a[t > 5.0]) > 0.05 and np.ptp(b[t > 5.0]) < 0.002  # then the nominal one
    assert bench.plant.coupled == 0  # the load now pushes on the nominal actuator
    events = read_events(tmp_path / "sine_60s.tdms")
    assert any(kind == "coupling" and "nominal" in text for _, kind, text in events)


def test_warm_up_loads_the_compiled_data_path(tmp_path) -> None:
    """In a fresh process, after the warm-ups, every compiled function of the data path is
    loaded with every argument type a run gives it: a real-time loop (or servo) never pays
    numba's start-up, nor a second specialisation's load, at a deadline. A replayed flight,
    recorded, diagnosed and reported, is the run: reading the recording back for its report
    once loaded a specialisation the warm-up had not."""
    import subprocess
    import sys

    code = (
        "import sys\n"
        "import drivers\n"
        "from emulators.warm import warm_up\n"
        "drivers.warm_up(); warm_up()\n"
        "from drivers.galil import datarecord_stream\n"
        "from drivers.ni6259 import frames\n"
        "from emulators.galil import plant, records, servo\n"
        "from emulators.ni6259 import channel_map\n"
        "from emulators.plant import kernel, sensing\n"
        "kernels = [kernel.run_samples, plant._run_builtin,\n"
        "           servo.record_all, records.pack, sensing.readings, channel_map.scan_codes,\n"
        "           frames._pack_words, frames.store_frames, frames.scale_codes,\n"
        "           datarecord_stream._decode]\n"
        "print([k.__name__ for k in kernels if not k.signatures])\n"
        "from numba.core.registry import CPUDispatcher\n"
        "every = {f'{m.__name__}.{n}': f for m in list(sys.modules.values())\n"
        "         if m.__name__.startswith(('drivers', 'emulators'))\n"
        "         for n, f in vars(m).items() if isinstance(f, CPUDispatcher)}\n"
        "before = {n: len(f.signatures) for n, f in every.items()}\n"
        "from hil.cli import main\n"
        "sys.argv = ['hil', 'replay', 'synthetic:3:3', '--faults', 'flight_jam',\n"
        f"            '--out', {str(tmp_path)!r}]\n"
        "try:\n"
        "    main()\n"
        "except SystemExit:\n"
        "    pass\n"
        "print({n: len(f.signatures) for n, f in every.items()\n"
        "       if len(f.signatures) > before[n]})\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=300, check=True).stdout
    lines = out.strip().splitlines()
    assert lines[0] == "[]", out
    assert lines[-1] == "{}", out  # nothing compiled or loaded during the run
