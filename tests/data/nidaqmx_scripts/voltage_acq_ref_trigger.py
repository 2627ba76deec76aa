"""A finite acquisition with an analog reference trigger, in the style of NI's example."""

import json

import nidaqmx
from _remote import options
from nidaqmx.constants import AcquisitionType, Slope

with nidaqmx.Task(grpc_options=options) as task:
    task.ai_channels.add_ai_voltage_chan("Dev1/ai0", min_val=-10.0, max_val=10.0)
    task.timing.cfg_samp_clk_timing(1000.0, sample_mode=AcquisitionType.FINITE,
                                    samps_per_chan=400)
    task.triggers.reference_trigger.cfg_anlg_edge_ref_trig(
        "Dev1/ai0", pretrigger_samples=100, trigger_slope=Slope.RISING, trigger_level=0.0)
    task.start()
    task.wait_until_done(timeout=20.0)
    data = task.read(number_of_samples_per_channel=400)

print(json.dumps({"n": len(data), "before": data[99], "at": data[100]}))
