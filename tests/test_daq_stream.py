"""The full FLEA channel set through the DAQ driver, lockstep, over the virtual CAN bus."""

from __future__ import annotations

import itertools
import warnings

import numpy as np
import pytest
from rig import Rig

from drivers.ni6259 import (
    AcquisitionType,
    DaqError,
    DaqGapWarning,
    DaqReadError,
    TerminalConfiguration,
    ThermocoupleType,
    frames,
)
from drivers.ni6259.stream_readers import AnalogMultiChannelReader

LOW = ["load_cell", "tc_nut_nominal", "tc_housing_nominal", "tc_nut_faulty", "tc_housing_faulty"]


@pytest.fixture
def rig():
    r = Rig()
    yield r
    r.close()


def low_speed_task(rig: Rig, samps: int = 1000):
    task = rig.daq.task("low")
    task.ai_channels.add_ai_voltage_chan("Dev1/ai0", "load_cell", TerminalConfiguration.DIFF,
                                         -10.0, 10.0)
    for k, name in enumerate(LOW[1:], start=1):
        task.ai_channels.add_ai_thrmcpl_chan(f"Dev1/ai{k}", name, 0.0, 200.0,
                                             thermocouple_type=ThermocoupleType.T, cjc_val=25.0)
    task.timing.cfg_samp_clk_timing(1000.0, sample_mode=AcquisitionType.CONTINUOUS,
                                    samps_per_chan=samps)
    return task


def high_speed_task(rig: Rig):
    task = rig.daq.task("high")
    task.ai_channels.add_ai_voltage_chan("Dev2/ai0:1", "accel", TerminalConfiguration.RSE,
                                         -5.0, 5.0)
    task.timing.cfg_samp_clk_timing(20000.0, sample_mode=AcquisitionType.CONTINUOUS,
                                    samps_per_chan=100000)
    return task


def test_full_channel_set_for_60_seconds(rig: Rig) -> None:
    rig.servo()
    rig.command("SB 2;OFC=0.6")  # load the faulty actuator
    low, high = low_speed_task(rig), high_speed_task(rig)
    low.start()
    high.start()
    counts = {"low": 0, "high": 0}
    step = 0.1
    worst = {"low": 0.0, "tc": 0.0, "high": 0.0}
    noise = rig.stand.params.noise
    for k in range(1, 601):
        t = k * step
        rig.sine("B", t)
        rig.clock.sleep_until(t)
        for task, key in ((low, "low"), (high, "high")):
            block = task.read_block(timeout=0.0)
            counts[key] += block.n_samples
            times = block.times()
            if key == "low":
                truth = 0.02 * rig.stand.sample("load_cell", times, noise=False)  # 0.02 V/N
                err = np.abs(block.column("load_cell") - truth)
                # one code of ±10 V is 0.305 mV; the amplifier sees the cell's noise
                assert err.max() < 10 / 32768 + 5 * 0.02 * noise.load_cell
                worst["low"] = max(worst["low"], err.max())
                for name in LOW[1:]:
                    tc = np.abs(block.column(name) - rig.stand.sample(name, times, noise=False))
                    # one code of ±0.1 V is 3.05 µV, about 0.08 K of type T
                    assert tc.max() < 0.1 + 5 * noise.thermocouple
                    worst["tc"] = max(worst["tc"], tc.max())
            else:
                for j, role in enumerate(("nominal", "faulty")):
                    truth = 0.1 * rig.stand.sample(f"accel_{role}", times, noise=False)
                    err = np.abs(block.data[:, j] - truth)
                    vib = rig.stand.params.vibration.noise * 0.1
                    assert err.max() < 5 / 32768 * 5 + 5 * vib
                    worst["high"] = max(worst["high"], err.max())
    assert counts == {"low": 60_000, "high": 1_200_000}
    for task in (low, high):
        assert task.in_stream.gaps == 0
        assert task.in_stream.reordered_frames == 0
        assert task.in_stream.late_frames == 0
        task.close()
    assert abs(rig.stand.force) > 50  # the load cell saw a real load


def test_gap_is_reported_not_hidden(rig: Rig) -> None:
    task = low_speed_task(rig)
    task.start()
    rig.clock.sleep_until(0.2)
    dev = rig.daq.devices
    dev.pump()
    frames_waiting = dev.data["Dev1"]
    assert len(frames_waiting) >= 3
    frames_waiting.remove(frames_waiting[1])  # lose one frame in transfer
    first, second = frames_waiting[0], frames_waiting[1]
    frames_waiting[0], frames_waiting[1] = second, first  # and deliver two out of order
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        block = task.read_block(timeout=0.0)
    assert block.n_samples == 200  # the count stays exact
    assert any(issubclass(w.category, DaqGapWarning) for w in caught)
    lost = np.isnan(block.data[:, 0]).sum()
    assert lost == task.in_stream.gaps > 0
    assert task.in_stream.reordered_frames >= 1
    task.close()


def test_slow_reader_gets_200279(rig: Rig) -> None:
    task = low_speed_task(rig, samps=1000)  # DAQmx buffers 10 000 samples at 1 kHz
    task.start()
    rig.clock.sleep_until(12.0)
    with pytest.raises(DaqReadError) as err:
        task.read(100, timeout=0.0)
    assert err.value.error_code == -200279
    assert len(task.read(100, timeout=0.0)[0]) == 100  # reading resumes at the newest data


def test_timeout_gives_200284(rig: Rig) -> None:
    task = low_speed_task(rig)
    task.start()
    rig.clock.sleep_until(0.1)
    with pytest.raises(DaqReadError) as err:
        task.read(2000, timeout=0.05)
    assert err.value.error_code == -200284


@pytest.mark.parametrize("channel, kwargs, code", [
    ("Dev1/ai40", {}, -200170),
    ("Dev9/ai0", {}, -200220),
    ("Dev1/x0", {}, -201237),
    ("Dev1/ai0", {"min_val": -20.0, "max_val": 20.0}, -200077),
    ("Dev1/ai8", {"terminal_config": TerminalConfiguration.DIFF}, -200077),
])
def test_bad_configuration_refused(rig: Rig, channel: str, kwargs: dict, code: int) -> None:
    task = rig.daq.task()
    with pytest.raises(DaqError) as err:
        task.ai_channels.add_ai_voltage_chan(channel, **kwargs)
    assert err.value.error_code == code


def test_rate_beyond_aggregate_limit(rig: Rig) -> None:
    task = rig.daq.task()
    task.ai_channels.add_ai_voltage_chan("Dev2/ai0:3", min_val=-10, max_val=10)
    task.timing.cfg_samp_clk_timing(400_000.0, sample_mode=AcquisitionType.CONTINUOUS)
    with pytest.raises(DaqError) as err:
        task.start()
    assert err.value.error_code == -200332


def test_range_coercion_and_return_shapes(rig: Rig) -> None:
    one = rig.daq.task("one")
    ch = one.ai_channels.add_ai_voltage_chan("Dev1/ai0", min_val=-2.5, max_val=2.5)
    assert ch.span == 5.0  # coerced up to the ±5 V range
    one.timing.cfg_samp_clk_timing(1000.0, sample_mode=AcquisitionType.CONTINUOUS)
    one.start()
    rig.clock.sleep_until(0.05)
    assert isinstance(one.read(timeout=0), float)
    assert len(one.read(5, timeout=0)) == 5
    one.close()
    many = low_speed_task(rig)
    many.start()
    rig.clock.sleep_until(0.2)
    assert len(many.read(timeout=0)) == 5
    rows = many.read(7, timeout=0)
    assert len(rows) == 5 and all(len(r) == 7 for r in rows)
    data = np.zeros((5, 50))
    assert AnalogMultiChannelReader(many.in_stream).read_many_sample(data, 50, timeout=0) == 50
    assert 20 < data[2].mean() < 30  # the nominal housing near ambient
    with pytest.raises(DaqError):
        AnalogMultiChannelReader(many.in_stream).read_many_sample(np.zeros((4, 10)), 10)


def test_nidaqmx_backend_names_what_is_missing() -> None:
    from drivers.ni6259 import DaqNotFoundError, DaqSystem

    try:
        import nidaqmx  # noqa: F401
    except ImportError:
        with pytest.raises(DaqNotFoundError, match="nidaqmx"):
            DaqSystem.open("nidaqmx")
    else:  # NI's package is here: without NI's driver the task says so
        system = DaqSystem.open("nidaqmx")
        try:
            system.task("probe").close()
        except DaqNotFoundError as exc:
            assert "NI-DAQmx" in str(exc)


def test_remote_bus_from_another_process() -> None:
    """`hil emulate daq --bus remote` serves both cards; the driver reads them in real time."""
    import re
    import subprocess
    import sys

    from drivers.ni6259 import DaqSystem

    proc = subprocess.Popen([sys.executable, "-m", "hil.cli", "emulate", "daq", "--bus",
                             "remote", "--listen", "127.0.0.1:0"], stdout=subprocess.PIPE,
                            text=True)
    try:
        url = re.search(r"(ws://\S+)", proc.stdout.readline()).group(1)
        with DaqSystem.open("can", bus="remote", url=url) as daq:
            task = daq.task("remote")
            task.ai_channels.add_ai_thrmcpl_chan("Dev1/ai2", "housing", 0, 200,
                                                 thermocouple_type=ThermocoupleType.T)
            task.timing.cfg_samp_clk_timing(1000.0, sample_mode=AcquisitionType.CONTINUOUS)
            task.start()
            block = task.read_block(500, timeout=10.0)
            assert block.n_samples == 500
            assert 20 < float(np.nanmean(block.data)) < 30  # a cold stand at ambient
            assert task.in_stream.gaps == 0
            task.close()
    finally:
        proc.terminate()
        proc.wait(timeout=10)


def test_card_fifo_overflow_is_reported() -> None:
    """A bus that takes no more frames fills the card's FIFO: the loss is reported, not hidden."""
    import can

    from drivers.ni6259 import DaqSystem
    from drivers.ni6259.system import CanDevices

    rig = Rig()
    try:
        small = can.Bus(interface="virtual", channel=rig.channel, rx_queue_size=40,
                        ignore_config=True)
        daq = DaqSystem("can", CanDevices(small))
        task = daq.task("overflow")
        task.ai_channels.add_ai_voltage_chan("Dev2/ai0:1", min_val=-5, max_val=5)
        task.timing.cfg_samp_clk_timing(20000.0, sample_mode=AcquisitionType.CONTINUOUS)
        task.start()
        rig.clock.sleep_until(0.5)  # 10 000 scans; the host's queue holds 40 frames
        card = rig.rack.card("Dev2")
        assert card.overflows >= 1 and card.lost_samples > 0
        with pytest.raises(DaqReadError) as err:
            while True:  # drain what got through, until the card's report arrives
                task.read_block(timeout=0.0)
                rig.clock.sleep_until(rig.clock.now() + 0.01)
        assert err.value.error_code == -200361
        assert task.in_stream.card_overflows >= 1
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            block = task.read_block(timeout=0.0)
            rig.clock.sleep_until(rig.clock.now() + 0.01)
            block = task.read_block(timeout=0.0)
        assert block.n_samples > 0
        assert task.in_stream.gaps > 0  # the lost scans read as NaN, with a warning
        assert any(issubclass(w.category, DaqGapWarning) for w in caught)
        task.close()
        daq.close()
    finally:
        rig.close()


def test_frames_codec_stores_shuffled_frames_by_scan_index() -> None:
    """The card's frames, shuffled, with one repeated after it was read and one foreign
    frame, land in the ring by scan index; reordering and lateness are counted."""
    rng = np.random.default_rng(3)
    codes = rng.integers(-32768, 32768, (100, 5)).astype(np.int16)  # 5 scans a frame
    payloads = frames.pack_scans(65534, 40, codes)  # the sequence wraps past 0xFFFF
    assert len(payloads) == 20
    order = rng.permutation(20)
    foreign = frames.pack_scans(0, 0, codes[:3, :2])[0]  # two channels: not this task's
    shuffled = [payloads[k] for k in order] + [foreign]
    ring = np.zeros((256, 5), np.int16)
    filled = np.zeros(256, bool)
    counts = np.zeros(2, np.int64)
    words = np.frombuffer(frames.join_frames(shuffled), "<u2")
    highest, expected = frames.store_frames(words, 5, ring, filled, 40, -1, counts)
    assert highest == 140
    assert np.array_equal(ring[40:140], codes) and filled[40:140].all() and not filled[:40].any()
    assert counts[0] == sum(1 for a, b in itertools.pairwise(order) if b != a + 1)
    assert expected == (65534 + order[-1] + 1) & 0xFFFF
    # the first frame again, after its scans were read: late, and not stored
    ring[40:45] = 0
    counts[:] = 0
    again = np.frombuffer(frames.join_frames([payloads[0]]), "<u2")
    assert frames.store_frames(again, 5, ring, filled, 60, expected, counts)[0] == -1
    assert counts[1] == 1 and not ring[40:45].any()
    with pytest.raises(ValueError, match="1 to 28 channels"):
        frames.pack_scans(0, 0, np.zeros((1, 29), np.int16))


def test_a_running_card_is_reserved_for_its_task(rig: Rig) -> None:
    """A second client on the bus can neither stop nor reconfigure a running acquisition
    (DAQmx's −50103), until the first task's lease lapses with its host."""
    from drivers.ni6259 import DaqError, DaqSystem
    from drivers.ni6259.constants import DAQmxErrors
    from drivers.ni6259.system import open_bus

    first = low_speed_task(rig)
    first.start()
    rig.clock.advance(0.5)
    intruder_daq = DaqSystem.open("can", bus="virtual", channel=rig.channel)
    try:
        second = intruder_daq.task("second")
        second.ai_channels.add_ai_voltage_chan("Dev1/ai5", "other", min_val=-10, max_val=10)
        second.timing.cfg_samp_clk_timing(1000.0, sample_mode=AcquisitionType.CONTINUOUS)
        with pytest.raises(DaqError) as refused:
            second.start()
        assert refused.value.error_code == DAQmxErrors.RESOURCE_RESERVED
        # a bare STOP frame, as any client could send one, changes nothing either
        bus = open_bus("virtual", rig.channel)
        import can

        from drivers.ni6259 import frames
        bus.send(can.Message(arbitration_id=0x100 + frames.CONFIG, is_fd=True,
                             is_extended_id=False, data=frames.config(frames.STOP, session=7)))
        bus.shutdown()
        for _ in range(20):  # the first task reads on, its lease renewed as it reads
            rig.clock.advance(0.2)
            block = first.read_block()
        assert block.n_samples > 0 and np.isfinite(block.data).all()
        assert first.in_stream.gaps == 0
        # the first task's host goes quiet (it died): after the lease, the card may be taken
        rig.clock.advance(4.0)
        second.start()
        rig.clock.advance(0.2)
        assert second.read_block().n_samples > 0
        second.close()
    finally:
        intruder_daq.close()


def test_what_nidaqmx_code_sends_that_the_driver_used_to_refuse(rig: Rig) -> None:
    """The terminal form of a channel name, a zero-sample finite acquisition (refused with
    DAQmx's code, not a ZeroDivisionError) and DAQmx's own code for a task without inputs."""
    from drivers.ni6259 import DaqError
    from drivers.ni6259.constants import DAQmxErrors

    task = rig.daq.task("slash")
    task.ai_channels.add_ai_voltage_chan("/Dev1/ai0", "load_cell", min_val=-10, max_val=10)
    assert task.ai_channels[0].physical_channel.endswith("ai0")
    with pytest.raises(DaqError) as finite:
        task.timing.cfg_samp_clk_timing(1000.0, sample_mode=AcquisitionType.FINITE,
                                        samps_per_chan=0)
    assert finite.value.error_code == DAQmxErrors.INVALID_ATTRIBUTE_VALUE == -200077
    task.close()
    empty = rig.daq.task("empty")
    with pytest.raises(DaqError) as no_inputs:
        empty.start()
    assert no_inputs.value.error_code == -200460  # DAQmxErrorReadNoInputChansInTask
    empty.close()


def test_analog_start_and_reference_triggers(rig: Rig) -> None:
    """Triggers as DAQmx's: an analog start edge drops the scans before the crossing; a
    reference edge keeps its pretrigger scans; a digital edge on an unwired PFI line never
    fires, so the read times out as on a real card with nothing connected."""
    from drivers.ni6259 import DaqReadError
    from drivers.ni6259.constants import DAQmxErrors, Slope

    task = rig.daq.task("trig")
    task.ai_channels.add_ai_voltage_chan("Dev1/ai0", "load_cell", min_val=-10, max_val=10)
    task.timing.cfg_samp_clk_timing(1000.0, sample_mode=AcquisitionType.FINITE,
                                    samps_per_chan=300)
    task.triggers.reference_trigger.cfg_anlg_edge_ref_trig("load_cell", 50, Slope.RISING,
                                                           0.0)
    task.start()
    rig.clock.advance(1.0)
    data = np.array(task.read(300, timeout=5.0))
    assert data.size == 300 and data[49] < 0.0 <= data[50]  # the edge after 50 scans
    assert task.acquisition_done()
    task.close()

    task = rig.daq.task("start")
    task.ai_channels.add_ai_voltage_chan("Dev1/ai0", "load_cell", min_val=-10, max_val=10)
    task.timing.cfg_samp_clk_timing(1000.0, sample_mode=AcquisitionType.FINITE,
                                    samps_per_chan=100)
    task.triggers.start_trigger.cfg_anlg_edge_start_trig("load_cell", Slope.FALLING, 0.0)
    task.start()
    rig.clock.advance(0.5)
    data = np.array(task.read(100, timeout=5.0))
    assert data[0] <= 0.0
    task.close()

    task = rig.daq.task("digital")
    task.ai_channels.add_ai_voltage_chan("Dev1/ai0", "load_cell", min_val=-10, max_val=10)
    task.timing.cfg_samp_clk_timing(1000.0, sample_mode=AcquisitionType.FINITE,
                                    samps_per_chan=100)
    task.triggers.start_trigger.cfg_dig_edge_start_trig("/Dev1/PFI0")
    task.start()
    rig.clock.advance(0.5)
    with pytest.raises(DaqReadError) as waited:
        task.read(100, timeout=0.2)
    assert waited.value.error_code == DAQmxErrors.SAMPLES_NOT_YET_AVAILABLE
    assert not task.acquisition_done()
    task.close()


def test_daqmx_logging_modes(rig: Rig, tmp_path) -> None:
    """``configure_logging`` as DAQmx's: LOG writes every acquired sample and refuses reads
    (−201301); LOG_AND_READ writes what is read; npTDMS indexes the file in time."""
    from nptdms import TdmsFile

    from drivers.ni6259 import DaqError
    from drivers.ni6259.constants import DAQmxErrors, LoggingMode, LoggingOperation

    path = tmp_path / "log.tdms"
    task = rig.daq.task("log")
    task.ai_channels.add_ai_voltage_chan("Dev1/ai0", "load_cell", min_val=-10, max_val=10)
    task.timing.cfg_samp_clk_timing(1000.0, sample_mode=AcquisitionType.FINITE,
                                    samps_per_chan=200)
    task.in_stream.configure_logging(path, LoggingMode.LOG, "run",
                                     LoggingOperation.CREATE_OR_REPLACE)
    task.start()
    rig.clock.advance(0.5)
    with pytest.raises(DaqError) as refused:
        task.read(10)
    assert refused.value.error_code == DAQmxErrors.READ_NOT_SUPPORTED_FOR_LOGGING_MODE
    task.stop()
    logged = TdmsFile.read(path)["run"]
    assert len(logged["load_cell"]) == 200
    assert logged.as_dataframe(time_index=True).index[-1] > 0.19
    task.close()


def test_done_control_buffers_and_single_channel_reads(rig: Rig) -> None:
    """nidaqmx's task calls: is_task_done / wait_until_done (−200560 past its timeout),
    control, cfg_input_buffer, read_all_avail_samp, AnalogSingleChannelReader."""
    from drivers.ni6259 import DaqError
    from drivers.ni6259.constants import DAQmxErrors
    from drivers.ni6259.stream_readers import AnalogSingleChannelReader
    from drivers.ni6259.task import TASK_START, TASK_STOP

    task = rig.daq.task("done")
    task.ai_channels.add_ai_voltage_chan("Dev1/ai0", "load_cell", min_val=-10, max_val=10)
    task.timing.cfg_samp_clk_timing(1000.0, sample_mode=AcquisitionType.FINITE,
                                    samps_per_chan=300)
    task.in_stream.cfg_input_buffer(5000)
    task.control(TASK_START)
    assert not task.is_task_done()
    with pytest.raises(DaqError) as late:
        task.wait_until_done(timeout=0.05)  # lockstep: no stand time has passed
    assert late.value.error_code == DAQmxErrors.WAIT_UNTIL_DONE_DOES_NOT_INDICATE_DONE
    rig.clock.advance(0.1)
    task.in_stream.read_all_avail_samp = True
    some = task.read(-1, timeout=0.0)  # what is there now, not the whole acquisition
    assert 0 < len(some) < 300
    rig.clock.advance(0.5)
    task.wait_until_done(timeout=1.0)
    assert task.is_task_done()
    rest = np.zeros(300 - len(some))
    got = AnalogSingleChannelReader(task.in_stream).read_many_sample(rest, timeout=1.0)
    assert got == rest.size and np.isfinite(rest).all()
    task.control(TASK_STOP)
    task.close()


def test_nidaqmx_constants_are_taken_as_they_are(rig: Rig) -> None:
    """Code that imports its constants from nidaqmx runs on the driver unchanged."""
    constants = pytest.importorskip("nidaqmx.constants")

    task = rig.daq.task("theirs")
    task.ai_channels.add_ai_voltage_chan("Dev1/ai0", "load_cell",
                                         constants.TerminalConfiguration.DIFF, -10.0, 10.0)
    task.ai_channels.add_ai_thrmcpl_chan("Dev1/ai2", "housing",
                                         units=constants.TemperatureUnits.DEG_F,
                                         thermocouple_type=constants.ThermocoupleType.T,
                                         cjc_source=constants.CJCSource.CONSTANT_USER_VALUE,
                                         cjc_val=77.0)
    task.timing.cfg_samp_clk_timing(1000.0, sample_mode=constants.AcquisitionType.CONTINUOUS)
    task.start()
    rig.clock.advance(0.2)
    data = task.read(100, timeout=2.0)
    assert 68 < float(np.mean(data[1])) < 86  # a 25 °C stand, in °F
    task.close()
