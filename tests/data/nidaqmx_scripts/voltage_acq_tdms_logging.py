"""DAQmx's own TDMS logging while reading, in the style of NI's example; the file is
written where the device server runs (here: the same machine), at the path the script gives."""

import json
import sys

import nidaqmx
from _remote import options
from nidaqmx.constants import AcquisitionType, LoggingMode, LoggingOperation
from nptdms import TdmsFile

path = sys.argv[2]
with nidaqmx.Task("logged", grpc_options=options) as task:
    task.ai_channels.add_ai_voltage_chan("Dev1/ai0", min_val=-10.0, max_val=10.0)
    task.ai_channels.add_ai_thrmcpl_chan("Dev1/ai2")
    task.timing.cfg_samp_clk_timing(1000.0, sample_mode=AcquisitionType.FINITE,
                                    samps_per_chan=500)
    task.in_stream.configure_logging(path, LoggingMode.LOG_AND_READ,
                                     operation=LoggingOperation.CREATE_OR_REPLACE)
    task.start()
    data = task.read(number_of_samples_per_channel=500, timeout=10.0)
    task.stop()

tdms = TdmsFile.read(path)
group = tdms["logged"]
print(json.dumps({"channels": [c.name for c in group.channels()],
                  "n": len(group["Dev1/ai0"]), "same": list(group["Dev1/ai0"][:5]) == data[0][:5],
                  "unit": group["Dev1/ai2"].properties["unit_string"]}))
