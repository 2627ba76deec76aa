"""Continuous acquisition read from an Every-N-Samples callback, in the style of NI's example."""

import json
import time

import nidaqmx
from _remote import options
from nidaqmx.constants import AcquisitionType

got = []

with nidaqmx.Task(grpc_options=options) as task:
    task.ai_channels.add_ai_voltage_chan("Dev1/ai0")
    task.timing.cfg_samp_clk_timing(1000.0, sample_mode=AcquisitionType.CONTINUOUS)

    def callback(task_handle, every_n_samples_event_type, number_of_samples, callback_data):
        got.append(len(task.read(number_of_samples_per_channel=number_of_samples)))
        return 0

    task.register_every_n_samples_acquired_into_buffer_event(100, callback)
    task.start()
    deadline = time.monotonic() + 10.0
    while len(got) < 5 and time.monotonic() < deadline:
        time.sleep(0.05)
    task.stop()

print(json.dumps({"callbacks": len(got) >= 5, "sizes": sorted(set(got))}))
