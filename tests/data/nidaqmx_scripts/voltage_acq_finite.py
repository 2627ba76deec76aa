"""A finite acquisition: wait until done, read it all, then one read too many."""

import json

import nidaqmx
from _remote import options
from nidaqmx.constants import READ_ALL_AVAILABLE, AcquisitionType
from nidaqmx.errors import DaqError

with nidaqmx.Task(grpc_options=options) as task:
    task.ai_channels.add_ai_voltage_chan("Dev1/ai0")
    task.timing.cfg_samp_clk_timing(1000.0, sample_mode=AcquisitionType.FINITE,
                                    samps_per_chan=500)
    task.start()
    task.wait_until_done(timeout=10.0)
    done = task.is_task_done()
    data = task.read(READ_ALL_AVAILABLE)
    try:
        task.read()
        past_end = None
    except DaqError as e:
        past_end = e.error_code
    task.stop()

try:
    with nidaqmx.Task(grpc_options=options) as task:
        task.ai_channels.add_ai_voltage_chan("Dev1/ai99")
    bad_channel = None
except DaqError as e:
    bad_channel = e.error_code

print(json.dumps({"n": len(data), "done": done, "past_end": past_end,
                  "bad_channel": bad_channel}))
