"""Channel objects, properties, a custom scale, raw and waveform reads, in the style of NI's
examples (channel creation and properties; a voltage acquisition read as waveforms)."""

import json

import nidaqmx
from _remote import options
from nidaqmx.constants import AcquisitionType, CJCSource, ThermocoupleType, VoltageUnits
from nidaqmx.scale import Scale

# an LM35-style sensor on a spare input, 10 mV/°C: the cold junction of the thermocouple
Scale.create_lin_scale("lm35_props", 100.0, 25.0, scaled_units="degC", grpc_options=options)

with nidaqmx.Task(grpc_options=options) as task:
    pair = task.ai_channels.add_ai_voltage_chan("Dev1/ai5:6", "spare", min_val=-10.0,
                                                max_val=10.0)
    pair.ai_max = 1.0
    pair.ai_min = -1.0
    ranges = [pair.ai_rng_high, pair.ai_rng_low]
    task.ai_channels.add_ai_voltage_chan("Dev1/ai7", "junction", min_val=0.0, max_val=50.0,
                                         units=VoltageUnits.FROM_CUSTOM_SCALE,
                                         custom_scale_name="lm35_props")
    housing = task.ai_channels.add_ai_thrmcpl_chan(
        "Dev1/ai2", "housing", 0.0, 100.0, thermocouple_type=ThermocoupleType.T,
        cjc_source=CJCSource.SCANNABLE_CHANNEL, cjc_channel="junction")
    task.timing.cfg_samp_clk_timing(1000.0, sample_mode=AcquisitionType.CONTINUOUS)
    task.start()
    waves = task.read_waveform(number_of_samples_per_channel=100)
    values = task.read(number_of_samples_per_channel=50)
    task.stop()
    names = [c.name for c in task.ai_channels]
    cjc = [housing.ai_thrmcpl_cjc_src.name, housing.ai_thrmcpl_cjc_chan.name]

# raw codes: nidaqmx sizes them from the channels' common range and sample size
with nidaqmx.Task(grpc_options=options) as task:
    task.ai_channels.add_ai_voltage_chan("Dev1/ai5:6", min_val=-1.0, max_val=1.0)
    task.timing.cfg_samp_clk_timing(1000.0, sample_mode=AcquisitionType.CONTINUOUS)
    task.start()
    raw = task.in_stream.read(number_of_samples_per_channel=50)

print(json.dumps({
    "pair": pair.name, "ranges": ranges, "names": names, "cjc": cjc,
    "wave_names": [w.channel_name for w in waves],
    "wave_units": [w.units for w in waves],
    "dt": waves[0].timing.sample_interval.total_seconds(),
    "housing": sum(waves[3].scaled_data) / 100.0,
    "junction": sum(waves[2].scaled_data) / 100.0,
    "raw": [str(raw.dtype), int(raw.size), int(abs(raw).max()) < 32768],
    "later_housing": sum(values[3]) / 50.0,
}))
