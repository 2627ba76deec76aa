"""Recordings read right in NI's tools: every channel a waveform on stand time that npTDMS
indexes in time, DAQmx's channel properties written, a lost sample NaN in its place (never
0 V), a time jump a new waveform — and the project's reader still gets the live blocks back."""

from __future__ import annotations

import numpy as np
from nptdms import TdmsFile

from drivers.streams import SampleBlock
from hil.records.recording import Recorder, read_blocks

SCALE = 10.0 / 32768  # volts per code on the ±10 V range


def _card_block(t0: float, n: int, rate: float = 1000.0, gap: slice | None = None):
    codes = np.arange(n, dtype=float)[:, None] % 300 - 150
    data = np.hstack([codes * SCALE, 25.0 + codes / 1000.0])
    if gap is not None:
        data[gap, 0] = np.nan  # frames lost on the bus: the driver reads NaN
    return SampleBlock("daq_low", t0, rate, ("load_cell", "tc_housing"), ("V", "degC"), data,
                       meta={"raw_scale": (SCALE, None)})


def test_a_recording_reads_right_in_nptdms(tmp_path) -> None:
    path = tmp_path / "run.tdms"
    live = [_card_block(0.0, 500), _card_block(0.5, 500, gap=slice(100, 150)),
            _card_block(1.0, 500), _card_block(5.0, 500)]  # 3.5 s jump before the last
    recorder = Recorder(path, {"name": "ni-tools"})
    for t, block in zip((0.4, 0.9, 1.4, 5.4), live, strict=True):
        recorder.add(block)
        recorder.tick(t)
    recorder.close()

    back = read_blocks(path)["daq_low"]
    assert len(back) == len(live)
    assert all(a.same_as(b) for a, b in zip(live, back, strict=True))

    tdms = TdmsFile.read(path)
    first, second = tdms["daq_low"], tdms["daq_low~1"]
    assert second.properties["part"] == 1
    frame = first.as_dataframe(time_index=True)  # every channel indexed in time
    assert list(frame.columns) == ["load_cell", "tc_housing"]
    assert frame.index[0] == 0.0 and np.isclose(frame.index[-1], 1.499)
    load = frame["load_cell"].to_numpy()
    assert np.isnan(load[600:650]).all() and not np.isnan(load[:600]).any()  # no 0 V
    later = second.as_dataframe(time_index=True)
    assert np.isclose(later.index[0], 5.0)  # the jump: a new waveform at its own start
    channel = first["load_cell"]
    assert channel.properties["wf_samples"] == 1500
    assert channel.properties["unit_string"] == "V"
    assert channel.properties["NI_ChannelName"] == "load_cell"
    assert first["tc_housing"].properties["NI_UnitDescription"] == "degC"


def test_thermocouples_are_kept_as_float32_degrees_and_read_back_exactly(tmp_path) -> None:
    """A thermocouple's °C is stored as float32 (NI's tools read degrees, at half the size of
    float64); the reader finds the card's code again and returns the driver's own float64
    reading, bit for bit, a saturated input and a lost sample included."""
    from drivers.ni6259 import thermocouple

    per_code = 0.1 / 32768.0
    codes = np.concatenate([np.arange(-200, 2600, 3.0), [9000.0, np.nan]])  # 9000: past 400 °C
    readings = thermocouple.from_code(codes, "T", 25.0, per_code)
    assert readings[-2] > 399.9  # the table's end: the code cannot be found from float32
    path = tmp_path / "tc.tdms"
    recorder = Recorder(path, {"name": "tc"})
    block = SampleBlock("daq_low", 0.0, 1000.0, ("tc_housing",), ("degC",),
                        readings.reshape(-1, 1),
                        meta={"thermocouple": (("T", 25.0, per_code),)})
    recorder.add(block)
    recorder.close()
    back = read_blocks(path)["daq_low"][0].data[:, 0]
    np.testing.assert_array_equal(back, readings)  # NaN where NaN, every other bit equal
    stored = TdmsFile.read(path)["daq_low"]["tc_housing"]
    assert stored[:].dtype == np.float32
    assert stored.properties["unit_string"] == "degC"
    assert np.nanmax(np.abs(stored[:] - readings)) < 1e-4  # what NI's tools show
