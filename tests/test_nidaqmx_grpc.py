"""NI's own nidaqmx, unmodified, reads the emulated NI-6259 cards through NI's gRPC Device
Server protocol: NI-style example scripts run in another process against the service, and
read what the project's driver reads from the same emulated stand."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("nidaqmx._stubs.nidaqmx_pb2_grpc", reason="needs nidaqmx[grpc]")

from drivers.clock import RealTimeClock
from drivers.ni6259 import DaqSystem, ThermocoupleType
from drivers.ni6259.grpc_server import DaqmxGrpcServer
from drivers.ni6259.system import CanDevices, open_bus
from emulators.stand import EmulatedStand

SCRIPTS = Path(__file__).parent / "data" / "nidaqmx_scripts"


@pytest.fixture(scope="module")
def served():
    """One emulated stand (cards on a virtual CAN bus, real time) and the gRPC service."""
    stand = EmulatedStand(0, galil=None)
    stand.start_realtime(RealTimeClock())
    devices = CanDevices(open_bus("virtual", stand.channel))
    server = DaqmxGrpcServer(devices)
    yield stand, server
    server.close()
    devices.close()
    stand.close()


def run_script(server: DaqmxGrpcServer, name: str, line: int = 0, *extra: str) -> dict:
    """One of the JSON lines the script printed (the first by default)."""
    done = subprocess.run([sys.executable, str(SCRIPTS / name), server.address, *extra],
                          cwd=SCRIPTS, capture_output=True, text=True, timeout=90)
    assert done.returncode == 0, done.stdout + done.stderr
    return json.loads(done.stdout.strip().splitlines()[line])


def test_on_demand_samples(served) -> None:
    stand, server = served
    out = run_script(server, "voltage_sample.py")
    assert isinstance(out["one"], float) and len(out["three"]) == 3
    assert out["names"] == ["Dev1/ai1", "Dev1/ai2"]
    # the same thermocouples through the project's driver: the stand at rest, 25 °C
    with DaqSystem.open("can", channel=stand.channel) as daq:
        task = daq.task("tc")
        task.ai_channels.add_ai_thrmcpl_chan("Dev1/ai1:2", thermocouple_type=ThermocoupleType.T,
                                             cjc_val=25.0)
        ours = task.read()
        task.close()
    assert np.allclose(out["temperatures"], ours, atol=0.5), (out["temperatures"], ours)


def test_thermocouple_types_and_units(served) -> None:
    """A type T pair read as type K in °F: the K function of the T pair's EMF, as DAQmx."""
    from drivers.ni6259 import thermocouple

    out = run_script(served[1], "voltage_sample.py", line=-1)
    assert out["kind"] == "K" and out["unit"] == "DEG_F"
    with DaqSystem.open("can", channel=served[0].channel) as daq:
        task = daq.task("tc")
        task.ai_channels.add_ai_thrmcpl_chan("Dev1/ai1", thermocouple_type=ThermocoupleType.T,
                                             cjc_val=25.0)
        t_c = task.read()
        task.close()
    emf = thermocouple.emf(t_c) - thermocouple.emf(25.0)  # the T pair's volts at the card
    expected_c = float(thermocouple.to_celsius(np.array([emf]),
                                               thermocouple.cold_junction_emf(25.0, "K"),
                                               "K")[0])
    assert abs(out["as_k_in_f"] - (expected_c * 9 / 5 + 32)) < 1.0


def test_continuous_acquisition(served) -> None:
    out = run_script(served[1], "cont_voltage_acq.py")
    assert out == {"total": 1000, "channels": [2] * 5, "rate": 1000.0, "mode": "CONTINUOUS",
                   "acquired_at_least": True, "rest_is_list": True}


def test_finite_acquisition_and_daqmx_errors(served) -> None:
    out = run_script(served[1], "voltage_acq_finite.py")
    assert out == {"n": 500, "done": True, "past_end": -200278, "bad_channel": -200170}


def test_every_n_samples_callbacks(served) -> None:
    out = run_script(served[1], "every_n_samples_event.py")
    assert out == {"callbacks": True, "sizes": [100]}


def test_hil_emulate_daq_serves_nidaqmx() -> None:
    """``hil emulate daq --grpc 127.0.0.1:0`` in its own process; nidaqmx reads a housing
    thermocouple from it here, and the stop leaves nothing running."""
    import re

    import grpc
    import nidaqmx
    from nidaqmx.constants import ThermocoupleType as NiThermocouple
    from nidaqmx.grpc_session_options import GrpcSessionOptions

    proc = subprocess.Popen([sys.executable, "-m", "hil.cli", "emulate", "daq", "--bus",
                             "virtual", "--grpc", "127.0.0.1:0"], stdout=subprocess.PIPE,
                            text=True)
    try:
        address = None
        for _ in range(5):
            m = re.search(r"gRPC service on (\S+)", proc.stdout.readline())
            if m:
                address = m.group(1)
                break
        assert address, "no gRPC address printed"
        channel = grpc.insecure_channel(address)
        with nidaqmx.Task(grpc_options=GrpcSessionOptions(channel, "")) as task:
            task.ai_channels.add_ai_thrmcpl_chan("Dev1/ai2", thermocouple_type=NiThermocouple.T)
            assert 20 < task.read() < 30  # a cold stand at ambient
        channel.close()
    finally:
        proc.terminate()
        assert proc.wait(timeout=10) == 0


def test_the_bridge_reads_its_cards_through_nidaqmx_over_grpc(tmp_path) -> None:
    """The real-hardware path for cards in another PC: ``daq = "nidaqmx-grpc://HOST:PORT"``.
    A run on a stand in its own process whose cards are reached only through NI's nidaqmx and
    the gRPC service records temperatures and loads as over CAN."""
    from stand_process import start_emulated_stand, write_scenario

    from hil.records.recording import read_blocks

    stand = start_emulated_stand("--grpc", "127.0.0.1:0")
    try:
        scenario = write_scenario(tmp_path, stand, name="grpc", duration=5.0)
        text = scenario.read_text().replace(f'daq = "can:remote:{stand.bus}"',
                                            f'daq = "nidaqmx-grpc://{stand.grpc}"')
        scenario.write_text(text)
        run = subprocess.run([sys.executable, "-m", "hil.cli", "run", str(scenario), "--speed",
                              "1", "--out", str(tmp_path)], capture_output=True, text=True,
                             timeout=180)
    finally:
        stand.close()
    assert run.returncode == 0, run.stdout + run.stderr
    low = read_blocks(tmp_path / "hil-grpc.tdms")["daq_low"]
    assert low and low[0].units[1] == "degC"
    housing = np.concatenate([b.column("tc_housing_faulty") for b in low])
    assert 20 < float(np.nanmean(housing)) < 30
    assert sum(b.n_samples for b in low) > 3000  # five seconds at 1 kHz, and the ramp-in


def test_finite_acquisition_with_a_reference_trigger(served) -> None:
    out = run_script(served[1], "voltage_acq_ref_trigger.py")
    assert out["n"] == 400 and out["before"] < 0.0 <= out["at"]


def test_daqmx_tdms_logging(served, tmp_path) -> None:
    path = tmp_path / "logged.tdms"
    out = run_script(served[1], "voltage_acq_tdms_logging.py", 0, str(path))
    assert out == {"channels": ["Dev1/ai0", "Dev1/ai2"], "n": 500, "same": True,
                   "unit": "degC"}


def test_channel_properties_scales_raw_and_waveforms(served) -> None:
    """One channel object for ``Dev1/ai5:6`` whose range follows ai_max/ai_min, a custom
    scale made through the service, a scanned cold junction, waveforms with NI's channel
    properties, and raw 16-bit reads, all through NI's unmodified nidaqmx."""
    out = run_script(served[1], "channel_properties.py")
    assert out["pair"] == "spare0:1" and out["ranges"] == [1.0, -1.0]
    assert out["names"] == ["spare0", "spare1", "junction", "housing"]
    assert out["cjc"] == ["SCANNABLE_CHANNEL", "junction"]
    assert out["wave_names"] == out["names"]
    assert out["wave_units"] == ["V", "V", "degC", "degC"]
    assert out["dt"] == pytest.approx(0.001)
    assert abs(out["junction"] - 25.0) < 1.0  # the spare input's noise around 0 V
    assert 15.0 < out["housing"] < 40.0 and abs(out["later_housing"] - out["housing"]) < 1.0
    assert out["raw"] == ["int16", 100, True]
