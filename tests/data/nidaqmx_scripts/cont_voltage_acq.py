"""Continuous acquisition on the internal clock, in the style of NI's example."""

import json

import nidaqmx
from _remote import options
from nidaqmx.constants import READ_ALL_AVAILABLE, AcquisitionType

with nidaqmx.Task(grpc_options=options) as task:
    task.ai_channels.add_ai_voltage_chan("Dev1/ai0:1", min_val=-10.0, max_val=10.0)
    task.timing.cfg_samp_clk_timing(1000.0, sample_mode=AcquisitionType.CONTINUOUS)
    task.start()
    total = 0
    chunks = []
    for _ in range(5):
        data = task.read(number_of_samples_per_channel=200)
        total += len(data[0])
        chunks.append(len(data))
    rate = task.timing.samp_clk_rate
    mode = task.timing.samp_quant_samp_mode.name
    acquired = task.in_stream.total_samp_per_chan_acquired
    rest = task.read(number_of_samples_per_channel=READ_ALL_AVAILABLE)
    task.stop()

print(json.dumps({"total": total, "channels": chunks, "rate": rate, "mode": mode,
                  "acquired_at_least": acquired >= 1000, "rest_is_list": isinstance(rest, list)}))
