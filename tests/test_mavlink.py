"""The aircraft-bus adapter on logs made here with pymavlink, damaged copies, and the shared
public flight logs (skipped when that folder is absent)."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from drivers.mavlink import MavlinkSourceError, read_log
from drivers.mavlink.synthetic import make_tlog
from hil.flight.aircraft import AircraftAdapter, RegimeClassifier, erits, isa_density, load_config

FLIGHTLOGS = Path(__file__).resolve().parents[2] / "shared" / "data" / "flightlogs"


def test_erits_and_load_against_hand_computed_values(tmp_path) -> None:
    log = read_log(make_tlog(tmp_path / "steady.tlog"))
    assert log.report.bad_data == 0 and not log.report.notes
    adapter = AircraftAdapter(load_config(), log.params)
    sp = adapter.setpoints(log.state, 100.0)
    last = dict(zip(sp.channels, sp.data[-1], strict=True))
    # 25 m/s = the UAV reference → 150 KIAS; 1 g; sea-level ISA density 1.225
    v_fts = 150 * 0.514444 / 0.3048
    expected_erits = (27.0 * 26.83 * 1.0 - v_fts) * 1.0  # = 471.24 ft/s
    assert last["erits"] == pytest.approx(expected_erits, rel=1e-3)
    # level-flight table: 800 lb peak to peak at 450 ft/s, 720 lb at 500 → 766.0 lb → ±38.3 N
    # on the stand (0.1 N per lb); mean 600 lb at 450, 580 at 500 → 591.5 lb → 59.15 N
    expected_p2p = 800 - (expected_erits - 450) / 50 * 80
    expected_mean = 600 - (expected_erits - 450) / 50 * 20
    assert last["load_amplitude"] == pytest.approx(expected_p2p * 0.10 / 2, rel=1e-3)
    assert last["load_mean"] == pytest.approx(expected_mean * 0.10, rel=1e-3)
    # delivered as the mean plus the variation at 0.4 Hz, on the stand's own time k / rate
    t_last = (sp.n_samples - 1) / 100.0
    assert last["force_setpoint"] == pytest.approx(
        last["load_mean"] + last["load_amplitude"] * math.sin(2 * math.pi * 0.4 * t_last))
    # PWM 1700 with MIN/TRIM/MAX 1100/1500/1900 → +0.5 → 20 mm
    assert last["position_setpoint"] == pytest.approx(0.020, abs=1e-6)
    assert last["regime"] == 0 and last["flags"] == 0


def test_pull_up_regime_with_hysteresis(tmp_path) -> None:
    log = read_log(make_tlog(tmp_path / "pull.tlog", seconds=12, pull_up=(4.0, 7.0)))
    sp = AircraftAdapter(load_config(), log.params).setpoints(log.state, 100.0)
    regime = sp.column("regime")
    t = sp.times() - sp.t0
    assert regime[t < 3.9].max() == 0  # level before
    assert regime[(t > 5.5) & (t < 6.9)].min() == 1  # pull-up once Nz has held high
    assert regime[t > 9.0].max() == 0  # back to level after
    # the pull-up table lies above the level one
    level = sp.column("load_mean")[t < 3.0].mean()
    assert sp.column("load_mean")[(t > 5.5) & (t < 6.9)].mean() > level
    assert (sp.column("load_amplitude")[(t > 5.5) & (t < 6.9)]
            > sp.column("load_amplitude")[t < 3.0].max()).all()


def test_bounds_act_with_flags_and_the_load_stays_in_range(tmp_path) -> None:
    """A push-over (Nz ≤ 0) once gave 22 333 ft/s; ERITS is now taken at the Nz floor, the
    load stays inside the stand's range with a slope the force loop can follow, and every
    bound that acted is flagged."""
    from hil.flight.aircraft import FLAG_ERITS_BOUND

    cfg = load_config()
    adapter = AircraftAdapter(cfg, {})
    for nz in (0.0, -1.0, 0.1):
        out = dict(zip(("x", "f", "erits", "regime", "nz", "kt", "rho", "flags", "mean", "amp"),
                       adapter.map_sample(0.0, {"airspeed": 25.0, "nz": nz,
                                                "press_abs": 1013.25}), strict=True))
        assert math.isfinite(out["erits"]) and out["erits"] < 2000.0
        assert int(out["flags"]) & FLAG_ERITS_BOUND
    log = read_log(make_tlog(tmp_path / "pull.tlog", seconds=12, pull_up=(4.0, 7.0)))
    sp = AircraftAdapter(cfg, log.params).setpoints(log.state, 100.0)
    force = sp.column("force_setpoint")
    assert np.abs(force).max() <= cfg["stand"]["max_force"] + 1e-9
    assert np.abs(np.diff(force)).max() * 100.0 <= cfg["stand"]["force_slew"]


def test_profile_indexing_is_exact() -> None:
    """The loop asks for k / rate; every sample of the block is played once, none skipped."""
    from drivers.streams import SampleBlock
    from hil.flight.aircraft import OUT_CHANNELS, OUT_UNITS, FlightProfile

    n = 1000
    data = np.zeros((n, len(OUT_CHANNELS)))
    data[:, 0] = np.arange(n)
    profile = FlightProfile(SampleBlock("s", 0.0, 100.0, OUT_CHANNELS, OUT_UNITS, data))
    played = [profile.position(k * 0.01) for k in range(n)]
    assert played == list(range(n))


def test_lookups_clamp_never_extrapolate() -> None:
    cfg = load_config()
    from hil.flight.aircraft import table_load

    assert table_load(cfg, "level", 100.0) == cfg["loads"]["level"]["load"][0]
    assert table_load(cfg, "level", 2000.0) == cfg["loads"]["level"]["load"][-1]
    assert isa_density(1013.25) == pytest.approx(1.225, rel=1e-4)
    assert erits(27, 26.83, 1.225, 0, 1, 1, 1) == pytest.approx(724.4, rel=1e-3)
    classifier = RegimeClassifier(cfg)
    assert classifier.update(0.0, 1.3) == "level"  # not held long enough yet


def damaged(path: Path, how: str) -> Path:
    data = bytearray(path.read_bytes())
    out = path.with_name(f"{path.stem}-{how}.tlog")
    if how == "flipped":  # one payload byte of a packet in the middle
        data[data.find(b"\xfd", len(data) // 2) + 12] ^= 0xFF
    elif how == "garbage":
        middle = len(data) // 2
        data[middle:middle] = bytes(range(256)) * 3
    elif how == "truncated":
        data = data[: len(data) * 2 // 3 + 5]
    elif how == "bogus_timestamp":
        # a corrupt timestamp on one record, then a bad packet right after it
        step = len(data) // 40
        at = step * 20
        start = data.find(b"\xfd", at) - 8
        data[start : start + 8] = b"\xff" * 8
        nxt = data.find(b"\xfd", start + 9)
        data[nxt + 12] ^= 0x55
    out.write_bytes(bytes(data))
    return out


@pytest.mark.parametrize("how", ["flipped", "garbage", "truncated", "bogus_timestamp"])
def test_damaged_logs_give_complete_or_reported_results(tmp_path, how: str) -> None:
    good = make_tlog(tmp_path / "good.tlog")
    clean = read_log(good)
    log = read_log(damaged(good, how))
    n_clean = clean.state.n_samples
    n = 0 if log.state is None else log.state.n_samples
    if how == "flipped":
        assert log.report.bad_data >= 1 and n >= n_clean - 2
    elif how == "garbage":
        assert log.report.bad_data >= 1 and n == n_clean
    elif how == "truncated":
        assert 0 < n < n_clean
        assert any("truncated" in note for note in log.report.notes)
    else:
        # pymavlink alone stops here silently; the reader notices and recovers the rest
        assert log.report.notes and "stopped at byte" in log.report.notes[0]
        assert log.report.recovered_messages > 0
        assert n >= n_clean - 3
    assert np.all(np.diff(log.state.times()) >= 0)  # on vehicle time, in order


def test_unreadable_log_is_a_clear_error(tmp_path) -> None:
    with pytest.raises(MavlinkSourceError, match="no such log"):
        read_log(tmp_path / "missing.tlog")
    bad = tmp_path / "not-a-log.bin"
    bad.write_bytes(b"\x00" * 100)
    with pytest.raises(MavlinkSourceError, match="no MAVLink, DataFlash or ULog messages in its "
                                                 "100 bytes"):
        read_log(bad)  # no crash, and no empty result that looks like a flight


@pytest.mark.skipif(not FLIGHTLOGS.is_dir(), reason="shared/data/flightlogs is not here")
@pytest.mark.parametrize("name", ["vtol.tlog", "pymavlink_test.BIN", "px4_sample_log_small.ulg"])
def test_shared_flight_logs_replay_to_the_end_without_an_alarm(tmp_path, name: str) -> None:
    """Public logs nobody here wrote, of three formats, replay to the end; the stand is
    healthy, and the diagnoser says so (every replay of vtol.tlog once ended in a false
    "motor current sensor scaling")."""
    import json
    import subprocess
    import sys

    run = subprocess.run([sys.executable, "-m", "hil.cli", "replay", str(FLIGHTLOGS / name),
                          "--out", str(tmp_path), "--json", str(tmp_path / "r.json")],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout + run.stderr
    stem = f"hil-replay-{Path(name).stem}"
    assert (tmp_path / f"{stem}.png").stat().st_size > 10_000
    assert (tmp_path / f"{stem}.tdms").exists()
    answer = json.loads((tmp_path / "r.json").read_text())
    assert answer["result"]["end"] == "complete"
    assert answer["diagnosis"]["detected_at"] is None, answer["diagnosis"]["events"][:3]
    report = answer["flight_log"]
    assert report["messages"] > 0 and report["servo_channels"]
    if name.endswith(".ulg"):  # a bench log: no airspeed, and the console says so
        assert "warning: no airspeed in the log" in " ".join(run.stdout.split())


@pytest.mark.skipif(not FLIGHTLOGS.is_dir(), reason="shared/data/flightlogs is not here")
def test_shared_logs_read_on_vehicle_time() -> None:
    tlog = read_log(FLIGHTLOGS / "vtol.tlog")
    assert tlog.report.bad_data == 0 and tlog.report.bytes_read == tlog.report.size
    assert not tlog.report.notes and tlog.report.messages == 23_894
    assert tlog.state.n_samples == 797
    assert math.isclose(tlog.state.times()[-1] - tlog.state.times()[0], 208.6, abs_tol=0.5)
    assert "SERVO1_MIN" in tlog.params
    dataflash = read_log(FLIGHTLOGS / "pymavlink_test.BIN")
    assert any("truncated" in note for note in dataflash.report.notes)
    assert "FORMAT_VERSION" in dataflash.params


def test_live_udp_equals_the_replayed_file(tmp_path) -> None:
    """A pymavlink sender on 127.0.0.1 streams a generated flight; the adapter's output from
    the live link equals the output from the file, and the live tlog replays the same."""
    import threading

    from stand_process import free_udp_port, send_tlog

    from drivers.mavlink.live import LiveSource

    flight = make_tlog(tmp_path / "flight.tlog", seconds=5.0, pull_up=(1.0, 3.0))
    port = free_udp_port()
    live = LiveSource(f"udpin:127.0.0.1:{port}", tlog=tmp_path / "live.tlog")
    try:
        sender = threading.Thread(target=send_tlog, args=(port, flight, 0.0005))
        sender.start()
        sender.join(timeout=30)
        live.wait_idle(idle=0.5, timeout=10)
    finally:
        live.close()
    from_live = live.result()
    from_file = read_log(flight)
    adapter = lambda log: AircraftAdapter(load_config(), log.params).setpoints(log.state, 100.0)  # noqa: E731
    assert adapter(from_live).same_as(adapter(from_file))
    assert adapter(read_log(tmp_path / "live.tlog")).same_as(adapter(from_file))


@pytest.mark.parametrize("generation", ["old", "new"])
def test_dataflash_logs_of_either_generation(tmp_path, generation) -> None:
    """ArduPilot before 3.3 logged TimeMS and RCOU Ch1…Ch8, after it TimeUS and C1…C14; the
    FMT records at the head of each log say which, and both read the same."""
    from drivers.mavlink.synthetic import make_dataflash

    log = read_log(make_dataflash(tmp_path / f"{generation}.bin", generation, seconds=3.0))
    assert log.report.notes == []
    assert log.state is not None and log.state.n_samples == 60
    assert set(log.state.column("servo1")) == {1700.0}
    assert log.state.times()[0] == pytest.approx(1.0)  # vehicle time, in seconds either way
    assert log.params["SERVO1_TRIM"] == 1500.0


@pytest.mark.parametrize("kind", ["binary", "text"])
def test_an_older_dataflash_log_replays(tmp_path, kind) -> None:
    import subprocess
    import sys

    from drivers.mavlink.synthetic import make_dataflash, make_dataflash_text

    path = (make_dataflash(tmp_path / "old.bin", "old", seconds=3.0) if kind == "binary"
            else make_dataflash_text(tmp_path / "old.log", "old", seconds=3.0))
    run = subprocess.run([sys.executable, "-m", "hil.cli", "replay", str(path), "--out",
                          str(tmp_path)], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "Traceback" not in run.stdout + run.stderr


def test_a_tlog_with_a_preamble_reads_as_without(tmp_path) -> None:
    flight = make_tlog(tmp_path / "flight.tlog", seconds=2.0)
    padded = tmp_path / "padded.tlog"
    padded.write_bytes(b"\x00\x01junk" + flight.read_bytes())
    plain, skipped = read_log(flight), read_log(padded)
    assert skipped.report.bad_data == 0
    assert skipped.report.notes == ["6 bytes before the first tlog record were skipped"]
    np.testing.assert_array_equal(skipped.state.data, plain.state.data)
    np.testing.assert_array_equal(skipped.state.times(), plain.state.times())


#: what is not a flight log, by file name (the name is the test's id: the contents are long)
NOT_LOGS = [
    ("empty.tlog", b"", "the file is empty"),
    ("random.bin", bytes(range(256)) * 20, "DataFlash or ULog messages in its 5120 bytes"),
    ("notes.tlog", b"take-off at noon\n" * 50, "in its 850 bytes: not a flight log (it is text)"),
    ("folder.tlog", None, "a folder, not a log file"),
    ("missing.ulg", "missing", "no such log file"),
    ("header.bin", b"\xa3\x95" + bytes(300), "a DataFlash header, then no readable message"),
    ("truncated.ulg", "ulog-head", "a PX4 ULog corrupt before its first data"),
]


@pytest.mark.parametrize(("name", "content", "says"), NOT_LOGS, ids=[n for n, _, _ in NOT_LOGS])
def test_what_is_not_a_flight_log_says_what_it_is(tmp_path, name, content, says) -> None:
    import subprocess
    import sys

    path = tmp_path / name
    if content is None:
        path.mkdir()
    elif content == "ulog-head":  # a ULog cut off inside its definitions
        path.write_bytes(b"ULog\x01\x12\x35\x01" + bytes(8) + b"\x20\x00B")
    elif content != "missing":
        path.write_bytes(content)
    with pytest.raises(MavlinkSourceError, match=re.escape(says)):
        read_log(path)
    run = subprocess.run([sys.executable, "-m", "hil.cli", "replay", str(path), "--out",
                          str(tmp_path)], capture_output=True, text=True, timeout=120)
    assert run.returncode == 2 and says in run.stderr and "Traceback" not in run.stderr


@pytest.mark.parametrize("generation", ["old", "new"])
def test_dataflash_text_logs_read_as_their_binary_twin(tmp_path, generation) -> None:
    """A DataFlash text log (Mission Planner's .log export) reads as the binary log of the
    same flight, to the float32 rounding the binary log stores."""
    from drivers.mavlink.synthetic import make_dataflash, make_dataflash_text

    text = read_log(make_dataflash_text(tmp_path / f"{generation}.log", generation, 3.0))
    binary = read_log(make_dataflash(tmp_path / f"{generation}.bin", generation, 3.0))
    assert text.report.notes == [] and text.state.n_samples == binary.state.n_samples == 60
    np.testing.assert_allclose(text.state.data, binary.state.data, rtol=1e-6, equal_nan=True)
    np.testing.assert_allclose(text.state.times(), binary.state.times())
    assert text.params == binary.params


def test_a_log_without_airspeed_warns_what_was_assumed(tmp_path) -> None:
    from hil.flight.replay import flight_scenario, report_lines

    path = make_tlog(tmp_path / "f.tlog", seconds=3.0)
    stripped = tmp_path / "no-airspeed.tlog"
    from pymavlink import mavutil

    from drivers.mavlink.reader import write_tlog_record

    log = mavutil.mavlogfile(str(path))
    with stripped.open("wb") as f:
        while (msg := log.recv_match(blocking=False)) is not None:
            if msg.get_type() != "VFR_HUD":
                write_tlog_record(f, msg, msg._timestamp)
    _, inputs = flight_scenario(read_log(stripped), "no-airspeed")
    report = inputs.results["flight_log"]
    assert report["missing"] == ["airspeed"]
    assert report["warnings"] == ["no airspeed in the log: 0 KIAS assumed throughout"]
    assert any("warning: no airspeed" in line for line in report_lines(report))


def test_only_the_autopilot_heartbeat_sets_the_flight_mode(tmp_path) -> None:
    """A ground station's and a camera's heartbeats (524 mode flips on one ArduSub log) are
    not the vehicle's flight mode."""
    import struct

    from pymavlink.dialects.v20 import ardupilotmega as mavlink

    from drivers.mavlink.synthetic import _Sink

    records = []
    autopilot = mavlink.MAVLink(_Sink(), srcSystem=1, srcComponent=1)
    gcs = mavlink.MAVLink(_Sink(), srcSystem=255, srcComponent=190)
    camera = mavlink.MAVLink(_Sink(), srcSystem=1, srcComponent=100)
    def put(mav, msg, t: float) -> None:
        records.append(struct.pack(">Q", int(t * 1e6)) + msg.pack(mav))

    for k in range(40):
        t = 1.7e9 + k * 0.05
        put(autopilot, autopilot.heartbeat_encode(1, 3, 0, 10, 4), t)  # AUTO (10)
        put(gcs, gcs.heartbeat_encode(6, 8, 0, 0, 4), t)  # a GCS: MAV_AUTOPILOT_INVALID
        put(camera, camera.heartbeat_encode(30, 3, 0, 2, 4), t)  # a camera, its own mode
        put(autopilot, autopilot.servo_output_raw_encode(int(k * 5e4), 0, 1500, 1500, 1500,
                                                         1500, 1500, 1500, 1500, 1500), t)
    path = tmp_path / "crowded.tlog"
    path.write_bytes(b"".join(records))
    log = read_log(path)
    assert set(log.state.column("mode")) == {10.0}
    assert log.report.other_heartbeats == 80


@pytest.mark.skipif(not FLIGHTLOGS.is_dir(), reason="shared/data/flightlogs is not here")
def test_the_shared_px4_ulog_reads_through_pyulog() -> None:
    log = read_log(FLIGHTLOGS / "px4_sample_log_small.ulg")
    assert log.state.n_samples == 65 and log.report.servo_channels == list(range(1, 9))
    assert log.report.missing == ["airspeed"]  # on the bench: no airspeed sensor reading
    assert log.params["SERVO3_MIN"] == 950.0  # PWM_MAIN_MIN3 carried over
    assert log.report.notes == ["1 logging dropout(s), 30 ms in all"]


def test_servo_time_past_its_uint32_wrap_runs_on() -> None:
    """SERVO_OUTPUT_RAW's time_usec is a uint32: a flight past 71.6 minutes wraps it to
    zero, and the state must run on (a two-hour flight is read, not cut or reversed)."""
    from pymavlink.dialects.v20 import ardupilotmega as mavlink

    from drivers.mavlink.state import SERVO_TIME_WRAP, StateBuilder, apply_mavlink

    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    sb = StateBuilder()
    times = [4294.0, 4294.5, 4295.0, 4295.5, 4296.0, 7200.0]
    for t in times:
        usec = round(t * 1e6) % 2**32
        msg = mav.servo_output_raw_encode(usec, 0, 1500, 1500, 1500, 1500, 1500, 1500, 1500,
                                          1500)
        apply_mavlink(sb, msg)
    got = [t for t, _ in sb.rows]
    assert got == pytest.approx(times, abs=1e-6)
    assert abs(SERVO_TIME_WRAP - 4294.967296) < 1e-9
