"""nidaqmx's enumerations, with nidaqmx's numeric values, so code written for one runs on both."""

from __future__ import annotations

from enum import IntEnum

READ_ALL_AVAILABLE = -1
WAIT_INFINITELY = -1.0


def member(enum: type[IntEnum], value) -> IntEnum:
    """``value`` as ``enum``'s member: ours, an int, or nidaqmx's own enum member (code that
    imports its constants from nidaqmx passes those)."""
    return enum(getattr(value, "value", value))


class TerminalConfiguration(IntEnum):
    DEFAULT = -1
    RSE = 10083
    NRSE = 10078
    DIFF = 10106
    PSEUDO_DIFF = 12529


class AcquisitionType(IntEnum):
    FINITE = 10178
    CONTINUOUS = 10123
    HW_TIMED_SINGLE_POINT = 12522


class ThermocoupleType(IntEnum):
    B = 10047
    E = 10055
    J = 10072
    K = 10073
    N = 10077
    R = 10082
    S = 10085
    T = 10086


class CJCSource(IntEnum):
    BUILT_IN = 10200
    CONSTANT_USER_VALUE = 10116
    SCANNABLE_CHANNEL = 10113


class VoltageUnits(IntEnum):
    VOLTS = 10348


class TemperatureUnits(IntEnum):
    DEG_C = 10143
    DEG_F = 10144
    K = 10325
    DEG_R = 10145


class Edge(IntEnum):
    RISING = 10280
    FALLING = 10171


class LoggingMode(IntEnum):
    OFF = 10231
    LOG = 15844
    LOG_AND_READ = 15842


class LoggingOperation(IntEnum):
    OPEN = 10437
    OPEN_OR_CREATE = 15846
    CREATE_OR_REPLACE = 15847
    CREATE = 15848


class Slope(IntEnum):
    RISING = 10280
    FALLING = 10171


class DAQmxErrors(IntEnum):
    """The nidaqmx error codes this driver raises."""

    SAMPLES_NO_LONGER_AVAILABLE = -200279
    SAMPLES_NOT_YET_AVAILABLE = -200284
    SAMPLES_WILL_NEVER_BE_AVAILABLE = -200278
    INPUT_FIFO_OVERFLOW = -200010
    INPUT_FIFO_OVERFLOW_2 = -200361
    INVALID_ATTRIBUTE_VALUE = -200077
    PHYSICAL_CHAN_DOES_NOT_EXIST = -200170
    INVALID_PHYS_CHAN_NAME = -201237
    INVALID_DEVICE_ID = -200220
    SAMP_RATE_TOO_HIGH = -200332
    PHYS_CHAN_MEAS_TYPE = -200431
    INVALID_TASK = -200088
    READ_NO_INPUT_CHANS_IN_TASK = -200460  # NIDAQmx.h DAQmxErrorReadNoInputChansInTask
    OPERATION_TIMED_OUT = -200474
    RESOURCE_RESERVED = -50103  # nidaqmx: PAL_RESOURCE_RESERVED
    DUPLICATE_TASK = -200089
    READ_BUFFER_TOO_SMALL = -200229
    ATTRIBUTE_NOT_SUPPORTED_IN_TASK_CONTEXT = -200452
    WAIT_UNTIL_DONE_DOES_NOT_INDICATE_DONE = -200560
    READ_NOT_SUPPORTED_FOR_LOGGING_MODE = -201301
    UNKNOWN = -1
