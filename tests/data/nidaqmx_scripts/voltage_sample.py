"""On-demand voltage and thermocouple samples, in the style of NI's examples."""

import json

import nidaqmx
from _remote import options
from nidaqmx.constants import CJCSource, TemperatureUnits, ThermocoupleType

with nidaqmx.Task(grpc_options=options) as task:
    task.ai_channels.add_ai_voltage_chan("Dev1/ai0")
    one = task.read()
    three = task.read(number_of_samples_per_channel=3)

with nidaqmx.Task(grpc_options=options) as task:
    task.ai_channels.add_ai_thrmcpl_chan(
        "Dev1/ai1:2", units=TemperatureUnits.DEG_C, thermocouple_type=ThermocoupleType.T,
        cjc_source=CJCSource.CONSTANT_USER_VALUE, cjc_val=25.0)
    temperatures = task.read()
    names = task.channel_names

print(json.dumps({"one": one, "three": three, "temperatures": temperatures, "names": names}))

with nidaqmx.Task(grpc_options=options) as task:
    # the stand's pairs are type T; read as type K in °F, as DAQmx would read a miswired one
    task.ai_channels.add_ai_thrmcpl_chan(
        "Dev1/ai1", units=TemperatureUnits.DEG_F, thermocouple_type=ThermocoupleType.K,
        cjc_source=CJCSource.CONSTANT_USER_VALUE, cjc_val=77.0)
    as_k_in_f = task.read()
    kind = task.ai_channels[0].ai_thrmcpl_type.name
    unit = task.ai_channels[0].ai_temp_units.name

print(json.dumps({"as_k_in_f": as_k_in_f, "kind": kind, "unit": unit}))
