"""The project's DAQ driver does what nidaqmx does for custom scales, channel ranges as one
object, channel properties, scanned cold junctions, raw and waveform reads, and events."""

from __future__ import annotations

import datetime as dt
import threading

import numpy as np
import pytest
from nptdms import TdmsFile
from rig import Rig

from drivers.ni6259 import AcquisitionType, DaqError, TerminalConfiguration, ThermocoupleType
from drivers.ni6259 import scale as scales
from drivers.ni6259.constants import CJCSource, DAQmxErrors, LoggingMode, VoltageUnits
from drivers.ni6259.scale import Scale
from drivers.ni6259.stream_readers import AnalogMultiChannelReader, AnalogSingleChannelReader


@pytest.fixture
def rig():
    r = Rig()
    yield r
    r.close()


@pytest.fixture
def scale_names():
    """Scales live for the process, as DAQmx's unsaved scales do: each test cleans up."""
    made: list[str] = []
    yield made
    for name in made:
        scales.delete(name)


def _continuous(task, rate: float = 1000.0) -> None:
    task.timing.cfg_samp_clk_timing(rate, sample_mode=AcquisitionType.CONTINUOUS)


def test_custom_scales_apply_and_choose_the_range(rig: Rig, scale_names) -> None:
    """A linear scale in newtons reads the load cell's volts × slope + intercept; its
    min/max in newtons pick the card's range from their volts; map, polynomial and table
    scales give what their definitions give; DAQmx's refusals keep their codes."""
    scale_names += ["lbf_cell", "map_cell", "poly_cell", "table_cell"]
    lin = Scale.create_lin_scale("lbf_cell", 40.0, 2.5, scaled_units="N")
    Scale.create_map_scale("map_cell", -10.0, 10.0, -400.0, 400.0, scaled_units="N")
    forward = [0.0, 40.0, 0.05]
    Scale.create_polynomial_scale("poly_cell", forward,
                                  Scale.calculate_reverse_poly_coeff(forward, -10, 10),
                                  scaled_units="N")
    Scale.create_table_scale("table_cell", [-10.0, 0.0, 10.0], [-400.0, 0.0, 400.0],
                             scaled_units="N")
    task = rig.daq.task("scaled")
    volts = task.ai_channels.add_ai_voltage_chan("Dev1/ai0", "volts", TerminalConfiguration.DIFF,
                                                 -10.0, 10.0)
    newtons = task.ai_channels.add_ai_voltage_chan(
        "Dev1/ai16", "newtons", TerminalConfiguration.DIFF, -60.0, 60.0,
        units=VoltageUnits.FROM_CUSTOM_SCALE, custom_scale_name="lbf_cell")
    assert volts.ai_rng_high == 10.0
    assert newtons.ai_rng_high == 2.0  # ±60 N is −1.56…+1.44 V: the ±2 V range
    assert newtons.ai_custom_scale_name == "lbf_cell" and newtons.unit == "N"
    for name in ("map_cell", "poly_cell", "table_cell"):
        task.ai_channels.add_ai_voltage_chan(f"Dev1/ai{len(task.ai_channels) + 1}", name,
                                             min_val=-350.0, max_val=350.0,
                                             units=VoltageUnits.FROM_CUSTOM_SCALE,
                                             custom_scale_name=name)
    _continuous(task)
    task.start()
    rig.clock.advance(0.2)
    data = np.array(task.read(100, timeout=2.0))
    task.close()
    assert np.isfinite(data).all()
    raw_volts = (data[1] - 2.5) / 40.0  # the scaled channel back to its volts
    assert np.all(np.abs(raw_volts) <= 2.0)
    np.testing.assert_allclose(lin.forward(lin.reverse(data[1])), data[1])
    for row in data[2:]:  # unwired inputs read their noise: a few mV, scaled by ≈40 N/V
        assert np.all(np.abs(row) < 40.0)

    with pytest.raises(DaqError) as used:
        Scale.create_lin_scale("lbf_cell", 1.0)
    assert used.value.error_code == DAQmxErrors.CUSTOM_SCALE_NAME_USED
    with pytest.raises(DaqError) as zero:
        Scale.create_lin_scale("flat", 0.0)
    assert zero.value.error_code == DAQmxErrors.ZERO_SLOPE_LINEAR_SCALE
    other = rig.daq.task("unknown scale")
    with pytest.raises(DaqError) as missing:
        other.ai_channels.add_ai_voltage_chan("Dev1/ai0", units=VoltageUnits.FROM_CUSTOM_SCALE,
                                              custom_scale_name="nobody")
    assert missing.value.error_code == DAQmxErrors.CUSTOM_SCALE_DOES_NOT_EXIST
    with pytest.raises(DaqError) as not_custom:
        other.ai_channels.add_ai_voltage_chan("Dev1/ai0", custom_scale_name="lbf_cell")
    assert not_custom.value.error_code == DAQmxErrors.UNITS_NOT_FROM_CUSTOM_SCALE
    other.close()
    tab = scales.find("table_cell")
    np.testing.assert_allclose(tab.forward([-20.0, 5.0, 20.0]), [-800.0, 200.0, 800.0])


def test_a_channel_range_is_one_object(rig: Rig) -> None:
    """``Dev2/ai0:1`` comes back as one channel object, named as DAQmx names it; setting
    ai_max sets both channels and re-chooses the range; a property that differs between
    them is −201467; properties are fixed while the task runs (−200557)."""
    task = rig.daq.task("accel")
    accel = task.ai_channels.add_ai_voltage_chan("Dev2/ai0:1", "accel", min_val=-5.0,
                                                 max_val=5.0)
    assert accel.name == "accel0:1" and len(accel) == 2
    assert [c.name for c in task.ai_channels] == ["accel0", "accel1"]
    assert accel.ai_rng_high == 5.0
    accel.ai_max = 1.0
    accel.ai_min = -1.0
    assert [c.ai_rng_high for c in task.ai_channels] == [1.0, 1.0]
    task.ai_channels["accel1"].ai_max = 0.2
    with pytest.raises(DaqError) as differ:
        _ = accel.ai_max
    assert differ.value.error_code == DAQmxErrors.ASSOCIATED_CHANS_HAVE_CONFLICTING_PROPS
    assert task.ai_channels["accel0:1"].ai_min == -1.0
    assert task.ai_channels.all.channel_names == ["accel0", "accel1"]
    unnamed = rig.daq.task("unnamed")
    both = unnamed.ai_channels.add_ai_voltage_chan("Dev1/ai5:6")
    assert both.name == "Dev1/ai5:6"
    both.ai_term_cfg = TerminalConfiguration.NRSE
    assert both.ai_term_cfg == TerminalConfiguration.NRSE
    unnamed.close()
    with pytest.raises(DaqError):
        accel.ai_max = 20.0  # beyond the card
    _continuous(task, 20000.0)
    task.start()
    with pytest.raises(DaqError) as running:
        accel.ai_max = 2.0
    assert running.value.error_code == DAQmxErrors.CANNOT_SET_PROPERTY_WHEN_TASK_RUNNING
    task.close()


def test_a_scanned_cold_junction_reads_as_the_same_constant(rig: Rig, scale_names) -> None:
    """SCANNABLE_CHANNEL: the junction's temperature is another channel of the task, sample
    by sample (here an LM35-style sensor on a spare input, 10 mV/°C through a custom scale).
    The reading equals the constant-junction reading at that channel's temperature."""
    scale_names.append("lm35")
    Scale.create_lin_scale("lm35", 100.0, 25.0, scaled_units="degC")  # 25 °C at 0 V
    task = rig.daq.task("cjc")
    task.ai_channels.add_ai_voltage_chan("Dev1/ai7", "junction", min_val=0.0, max_val=50.0,
                                         units=VoltageUnits.FROM_CUSTOM_SCALE,
                                         custom_scale_name="lm35")
    task.ai_channels.add_ai_thrmcpl_chan("Dev1/ai2", "scanned", 0.0, 200.0,
                                         thermocouple_type=ThermocoupleType.T,
                                         cjc_source=CJCSource.SCANNABLE_CHANNEL,
                                         cjc_channel="junction")
    task.ai_channels.add_ai_voltage_chan("Dev1/ai8", "housing_volts", min_val=-0.1,
                                         max_val=0.1)
    _continuous(task)
    task.start()
    rig.clock.advance(0.3)
    junction, scanned, _ = (np.array(r) for r in task.read(200, timeout=2.0))
    task.close()
    assert np.all(np.abs(junction - 25.0) < 1.0)  # the spare input's noise around 0 V

    # the same pair at once with a constant 25 °C junction: the reading moves by the
    # junction's difference from 25 °C (type T's Seebeck coefficient is flat near 25 °C)
    constant = rig.daq.task("constant cjc")
    constant.ai_channels.add_ai_thrmcpl_chan("Dev1/ai2", "constant", 0.0, 200.0,
                                             thermocouple_type=ThermocoupleType.T, cjc_val=25.0)
    _continuous(constant)
    constant.start()
    rig.clock.advance(0.3)
    fixed = np.array(constant.read(200, timeout=2.0))
    constant.close()
    shift = float(np.mean(junction)) - 25.0
    assert abs(float(np.mean(scanned)) - (float(np.mean(fixed)) + shift)) < 0.05
    assert 15.0 < float(np.mean(scanned)) < 40.0  # the stand's housing, near ambient

    refused = rig.daq.task("no cjc")
    with pytest.raises(DaqError) as builtin:
        refused.ai_channels.add_ai_thrmcpl_chan("Dev1/ai2", cjc_source=CJCSource.BUILT_IN)
    assert builtin.value.error_code == DAQmxErrors.BUILT_IN_CJC_SRC_NOT_SUPPORTED
    with pytest.raises(DaqError) as unnamed:
        refused.ai_channels.add_ai_thrmcpl_chan("Dev1/ai2",
                                                cjc_source=CJCSource.SCANNABLE_CHANNEL)
    assert unnamed.value.error_code == (
        DAQmxErrors.CJC_CHAN_NAME_MUST_BE_SET_WHEN_CJC_SRC_IS_SCANNABLE_CHAN)
    refused.ai_channels.add_ai_thrmcpl_chan("Dev1/ai2", cjc_source=CJCSource.SCANNABLE_CHANNEL,
                                            cjc_channel="Dev1/ai9")
    refused.timing.cfg_samp_clk_timing(1000.0, sample_mode=AcquisitionType.CONTINUOUS)
    with pytest.raises(DaqError) as absent:
        refused.start()  # DAQmx checks the junction's channel when the task is verified
    assert absent.value.error_code == DAQmxErrors.CJC_CHAN_NOT_SPECD
    refused.close()


def test_raw_reads_are_the_cards_codes(rig: Rig, tmp_path) -> None:
    """``in_stream.read`` gives the 16-bit codes scan-interleaved; DAQmx's own log of the
    same samples (LOG_AND_READ) holds exactly codes × volts per code."""
    task = rig.daq.task("raw")
    task.ai_channels.add_ai_voltage_chan("Dev1/ai0", "load_cell", TerminalConfiguration.DIFF,
                                         -10.0, 10.0)
    task.ai_channels.add_ai_voltage_chan("Dev1/ai5", "spare", min_val=-0.2, max_val=0.2)
    _continuous(task)
    task.in_stream.configure_logging(tmp_path / "raw.tdms", LoggingMode.LOG_AND_READ)
    task.start()
    rig.clock.advance(0.2)
    raw = task.in_stream.read(150)
    task.close()
    assert raw.dtype == np.int16 and raw.shape == (300,)
    assert task.in_stream.raw_data_width == 2
    codes = raw.reshape(150, 2)
    logged = TdmsFile.read(tmp_path / "raw.tdms")
    group = logged.groups()[0]
    np.testing.assert_allclose(group["load_cell"][:], codes[:, 0] * 10.0 / 32768.0, rtol=1e-6)
    np.testing.assert_allclose(group["spare"][:], codes[:, 1] * 0.2 / 32768.0, rtol=1e-6)


def test_waveform_reads_carry_time_and_names(rig: Rig) -> None:
    """read_waveform and the readers' read_waveform(s) give nitypes waveforms with t0, Δt,
    NI_ChannelName and NI_UnitDescription; consecutive reads' t0 differ by their length."""
    pytest.importorskip("nitypes")
    from nitypes.waveform import AnalogWaveform

    task = rig.daq.task("waves")
    task.ai_channels.add_ai_thrmcpl_chan("Dev1/ai2", "housing", 0.0, 200.0,
                                         thermocouple_type=ThermocoupleType.T)
    _continuous(task)
    before = dt.datetime.now(dt.timezone.utc)
    task.start()
    rig.clock.advance(0.3)
    first = task.read_waveform(100, timeout=2.0)
    second = AnalogWaveform(0)
    got = AnalogSingleChannelReader(task.in_stream).read_waveform(second, 50, timeout=2.0)
    task.close()
    assert got == 50 and second.sample_count == 50
    assert first.channel_name == "housing" and first.units == "degC"
    assert first.timing.sample_interval == dt.timedelta(milliseconds=1)
    assert first.timing.timestamp >= before - dt.timedelta(seconds=1)
    step = second.timing.timestamp - first.timing.timestamp
    assert abs(step.total_seconds() - 0.1) < 1e-6
    assert 15.0 < float(np.mean(first.scaled_data)) < 40.0

    multi = rig.daq.task("multi waves")
    multi.ai_channels.add_ai_voltage_chan("Dev2/ai0:1", "accel")
    _continuous(multi, 20000.0)
    multi.start()
    rig.clock.advance(0.05)
    rig.clock.advance(0.05)  # a lockstep card's frames arrive one advance behind
    targets = [AnalogWaveform(0), AnalogWaveform(0)]
    assert AnalogMultiChannelReader(multi.in_stream).read_waveforms(targets, 500,
                                                                     timeout=2.0) == 500
    multi.close()
    assert [w.channel_name for w in targets] == ["accel0", "accel1"]
    assert targets[0].timing.sample_interval == dt.timedelta(microseconds=50)


def test_every_n_and_done_events_fire_from_their_own_thread(rig: Rig) -> None:
    """NI's pattern: register a callback that reads N samples, start, wait. Each callback
    reads the next N scans in order; a finite task's Done event fires once, after them."""
    task = rig.daq.task("events")
    task.ai_channels.add_ai_voltage_chan("Dev1/ai0", "load_cell", min_val=-10, max_val=10)
    task.timing.cfg_samp_clk_timing(1000.0, sample_mode=AcquisitionType.FINITE,
                                    samps_per_chan=1000)
    read: list[int] = []
    threads: set[str] = set()
    done = threading.Event()

    def every_n(task_handle, event_type, number_of_samples, callback_data):
        threads.add(threading.current_thread().name)
        data = task_handle.read(number_of_samples_per_channel=number_of_samples)
        read.append(len(data))
        return 0

    def finished(task_handle, status, callback_data):
        assert status == 0
        done.set()
        return 0

    task.register_every_n_samples_acquired_into_buffer_event(100, every_n)
    task.register_done_event(finished)
    with pytest.raises(DaqError) as twice:
        task.register_done_event(finished)
    assert twice.value.error_code == DAQmxErrors.DONE_EVENT_ALREADY_REGISTERED
    task.start()
    for _ in range(200):  # bounded: the stand advances 10 ms a turn, 2 s at most
        if done.is_set() and len(read) == 10:
            break
        rig.clock.advance(0.01)
        done.wait(0.005)
    assert done.is_set()
    assert read == [100] * 10
    assert threading.current_thread().name not in threads
    assert task.in_stream.curr_read_pos == 1000
    task.close()

    on_demand = rig.daq.task("on demand")
    on_demand.ai_channels.add_ai_voltage_chan("Dev1/ai0")
    on_demand.register_every_n_samples_acquired_into_buffer_event(10, every_n)
    with pytest.raises(DaqError) as unbuffered:
        on_demand.start()
    assert unbuffered.value.error_code == (
        DAQmxErrors.EVERY_N_SAMPLES_EVENT_NOT_SUPPORTED_FOR_NON_BUFFERED_TASKS)
    on_demand.close()
