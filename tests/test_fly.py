"""``hil fly`` end to end: a pymavlink sender on 127.0.0.1 streams a generated flight while
the bridge, in a subprocess, flies the emulated stand from it in real time."""

from __future__ import annotations

import json
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
from pymavlink import mavutil
from stand_process import free_udp_port, send_tlog

from drivers.mavlink.synthetic import make_tlog
from hil.records.recording import read_blocks


def test_hil_fly_follows_a_live_link(tmp_path) -> None:
    flight = make_tlog(tmp_path / "flight.tlog", seconds=5.0, pwm=1700)
    port = free_udp_port()
    fly = subprocess.Popen([sys.executable, "-m", "hil.cli", "fly", "--mavlink",
                            f"udpin:127.0.0.1:{port}", "--duration", "6", "--out",
                            str(tmp_path)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                           text=True)
    done = threading.Event()

    def send() -> None:  # the flight again and again, paced, until the bridge has finished
        tx = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}")
        deadline = time.monotonic() + 150
        while not done.is_set() and time.monotonic() < deadline:
            log = mavutil.mavlogfile(str(flight))
            while not done.is_set() and (msg := log.recv_match(blocking=False)) is not None:
                tx.write(msg.get_msgbuf())
                time.sleep(0.005)
        tx.close()

    sender = threading.Thread(target=send)
    sender.start()
    try:
        out, _ = fly.communicate(timeout=150)
    finally:
        done.set()
        sender.join(timeout=10)
    assert fly.returncode == 0, out
    assert "Traceback" not in out
    streams = read_blocks(tmp_path / "hil-fly.tdms")
    setpoints = np.concatenate([b.data[:, 0] for b in streams["setpoints"]])
    assert setpoints.max() > 0.005  # the servo output above trim moved the test actuator
    assert streams["aircraft"] and streams["aircraft.setpoints"]  # the flight, as flown
    assert (tmp_path / "hil-fly.tlog").stat().st_size > 0


def test_hil_fly_trips_when_the_aircraft_goes_silent(tmp_path) -> None:
    """The sender stops after a few seconds: the run is not "complete", it trips (exit 1)
    with the reason, and the stand is stopped like any other end."""
    flight = make_tlog(tmp_path / "flight.tlog", seconds=3.0, pwm=1700)
    port = free_udp_port()
    fly = subprocess.Popen([sys.executable, "-m", "hil.cli", "fly", "--mavlink",
                            f"udpin:127.0.0.1:{port}", "--duration", "120", "--quiet", "1.5",
                            "--out", str(tmp_path)], stdout=subprocess.PIPE,
                           stderr=subprocess.STDOUT,
                           text=True)

    def send_once() -> None:  # until the bridge has heard something, then three seconds
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not (tmp_path / "hil-fly.tdms").exists():
            time.sleep(0.1)
        send_tlog(port, flight, 0.01)

    sender = threading.Thread(target=send_once)
    sender.start()
    out, _ = fly.communicate(timeout=150)
    sender.join(timeout=10)
    flat = " ".join(out.split())
    assert fly.returncode == 1, out
    assert "aircraft: aircraft link: link quiet: nothing from the aircraft for" in flat
    assert "(limit 1.5 s)" in flat


def test_hil_fly_trips_when_nothing_is_ever_heard(tmp_path) -> None:
    port = free_udp_port()
    answer = tmp_path / "fly.json"
    fly = subprocess.run([sys.executable, "-m", "hil.cli", "fly", "--mavlink",
                          f"udpin:127.0.0.1:{port}", "--duration", "60", "--out", str(tmp_path),
                          "--json", str(answer)],
                         capture_output=True, text=True, timeout=150)
    # the run's own end and reason, whole, if it ended any other way
    why = json.loads(answer.read_text())["result"] if answer.exists() else fly.stderr
    assert fly.returncode == 1, why
    assert "no MAVLink message in the first 10 s" in " ".join(fly.stdout.split()), why


def test_a_live_flight_takes_the_vehicle_calibration_and_slews(tmp_path) -> None:
    """The vehicle's SERVO1_* parameters reach the live mapping as they reach a replay's,
    and the live position moves no faster than the actuator can follow."""
    from pymavlink.dialects.v20 import ardupilotmega as mavlink

    from drivers.mavlink.live import LiveSource
    from hil.flight.aircraft import AircraftAdapter, load_config
    from hil.flight.replay import LiveFlightProfile

    port = free_udp_port()
    source = LiveSource(f"udpin:127.0.0.1:{port}")
    cfg = load_config()
    try:
        tx = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=1)
        for name, value in (("SERVO1_MIN", 1100.0), ("SERVO1_TRIM", 1500.0),
                            ("SERVO1_MAX", 2300.0), ("SERVO1_REVERSED", 0.0)):
            tx.mav.param_value_send(name.encode(), value, mavlink.MAV_PARAM_TYPE_REAL32, 4, 0)
        for k in range(20):  # a step to PWM 1900: half of the travel above trim, at MAX 2300
            tx.mav.servo_output_raw_send(1000 * (1000 + 10 * k), 0, 1900, *([1500] * 7))
            time.sleep(0.005)
        source.wait_idle(idle=0.3, timeout=10)
        profile = LiveFlightProfile(source, AircraftAdapter(cfg, {}), 10.0)
        positions = [profile.position(k * 0.01) for k in range(200)]
        tx.close()
    finally:
        source.close()
    amplitude, speed = cfg["stand"]["stroke_amplitude"], cfg["stand"]["max_speed"]
    assert positions[-1] == pytest.approx(0.5 * amplitude)  # MAX 2300, not the default 1900
    assert max(np.abs(np.diff([0.0, *positions]))) <= speed * 0.01 + 1e-12


def test_live_and_replay_of_the_same_bytes_give_the_same_setpoints(tmp_path) -> None:
    """A pymavlink sender streams a synthetic flight (manoeuvres, pull-ups, a varying load);
    the live profile, LATENCY behind the vehicle, plays bit for bit the setpoints a replay
    of the same bytes plays — position and load, cycle for cycle."""
    from drivers.mavlink import read_log
    from drivers.mavlink.live import LiveSource
    from drivers.mavlink.synthetic import make_flight
    from hil.flight.aircraft import AircraftAdapter, FlightProfile, load_config
    from hil.flight.replay import LiveFlightProfile

    flight = make_flight(tmp_path / "flight.tlog", seconds=20.0, seed=11)
    port = free_udp_port()
    source = LiveSource(f"udpin:127.0.0.1:{port}", tlog=tmp_path / "live.tlog")
    try:
        send_tlog(port, flight, 0.0002)
        source.wait_idle(idle=0.5, timeout=20)
        live = LiveFlightProfile(source, AircraftAdapter(load_config(), {}), 30.0)
        cycles = range(2500)
        played = [(live.position(k / 100), live.force(k / 100)) for k in cycles]
    finally:
        source.close()
    for path in (flight, tmp_path / "live.tlog"):
        replayed = read_log(path)
        setpoints = AircraftAdapter(load_config(), replayed.params).setpoints(replayed.state, 100.0)
        replay = FlightProfile(setpoints)
        lag = round(LiveFlightProfile.LATENCY * 100)
        n = setpoints.n_samples
        expected = [(replay.position(i / 100), replay.force(i / 100)) for i in range(n)]
        assert played[:lag] == [(0.0, 0.0)] * lag
        assert played[lag:lag + n] == expected


def test_a_live_flight_asks_the_vehicle_for_its_servo_calibration(tmp_path) -> None:
    """A vehicle that streams servo outputs but never sends SERVO1_* (its ground station
    fetched them, not us) is asked with PARAM_REQUEST_READ; its answers calibrate the live
    mapping as a replay's log parameters would."""
    import threading

    from pymavlink.dialects.v20 import ardupilotmega as mavlink

    from drivers.mavlink.live import LiveSource
    from hil.flight.aircraft import AircraftAdapter, load_config
    from hil.flight.replay import LiveFlightProfile

    port = free_udp_port()
    source = LiveSource(f"udpin:127.0.0.1:{port}", servo_channel=1)
    calibration = {"SERVO1_MIN": 1100.0, "SERVO1_TRIM": 1500.0, "SERVO1_MAX": 2300.0,
                   "SERVO1_REVERSED": 0.0}
    asked: list[str] = []
    stop = threading.Event()

    def vehicle() -> None:
        tx = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=1,
                                        source_component=1)
        k = 0
        while not stop.is_set() and k < 1000:
            tx.mav.heartbeat_send(1, 3, 0, 10, 4)
            tx.mav.servo_output_raw_send(1000 * (1000 + 20 * k), 0, 1900, *([1500] * 7))
            while (req := tx.recv_match(type="PARAM_REQUEST_READ", blocking=False)) is not None:
                name = req.param_id.rstrip("\x00")
                asked.append(name)
                tx.mav.param_value_send(name.encode(), calibration[name],
                                        mavlink.MAV_PARAM_TYPE_REAL32, 4, 0)
            k += 1
            time.sleep(0.02)
        tx.close()

    sender = threading.Thread(target=vehicle)
    sender.start()
    try:
        deadline = time.monotonic() + 15
        while len(source.builder.params) < 4 and time.monotonic() < deadline:
            time.sleep(0.05)
        cfg = load_config()
        profile = LiveFlightProfile(source, AircraftAdapter(cfg, {}), 10.0)
        positions = [profile.position(k * 0.01) for k in range(200)]
    finally:
        stop.set()
        sender.join(timeout=10)
        source.close()
    assert sorted(set(asked)) == sorted(calibration)
    assert source.builder.params == calibration
    assert positions[-1] == pytest.approx(0.5 * cfg["stand"]["stroke_amplitude"])


@pytest.mark.parametrize(("args", "says"), [
    (["--faults", "no_such_injection"], "no injection file 'no_such_injection'"),
    (["--quiet", "0"], "--quiet 0: between 0.1 and 60 s"),
])
def test_hil_fly_refuses_bad_options_before_listening(tmp_path, args, says) -> None:
    port = free_udp_port()
    fly = subprocess.run([sys.executable, "-m", "hil.cli", "fly", "--mavlink",
                          f"udpin:127.0.0.1:{port}", "--duration", "5", "--out", str(tmp_path),
                          *args], capture_output=True, text=True, timeout=60)
    assert fly.returncode == 2, fly.stdout + fly.stderr
    assert says in fly.stderr and "Traceback" not in fly.stderr
    assert not list(tmp_path.glob("*.tdms"))
