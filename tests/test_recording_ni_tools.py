"""Recordings read right in NI's tools: every channel a waveform on stand time that npTDMS
indexes in time, DAQmx's channel properties written, a lost sample NaN in its place (never
0 V), a time jump a new waveform — and the project's reader still gets the live blocks back."""

from __future__ import annotations

import numpy as np
from nptdms import TdmsFile

from drivers.streams import SampleBlock
from hil.recording import Recorder, read_blocks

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
