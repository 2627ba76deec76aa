"""nidaqmx's enumerations, with nidaqmx's numeric values, so code written for one runs on both."""

from __future__ import annotations

from enum import IntEnum
from typing import Any, TypeVar

READ_ALL_AVAILABLE = -1
WAIT_INFINITELY = -1.0


E = TypeVar("E", bound=IntEnum)


def member(enum: type[E], value: Any) -> E:
    """``value`` as ``enum``'s member.

    Ours, an int, or nidaqmx's own enum member (code that imports its constants from nidaqmx passes
    those).
    """
    return enum(getattr(value, "value", value))


class TerminalConfiguration(IntEnum):
    """DAQmx's terminal configurations (their DAQmx values)."""
    DEFAULT = -1
    RSE = 10083
    NRSE = 10078
    DIFF = 10106
    PSEUDO_DIFF = 12529


class AcquisitionType(IntEnum):
    """DAQmx's sample modes."""
    FINITE = 10178
    CONTINUOUS = 10123
    HW_TIMED_SINGLE_POINT = 12522


class ThermocoupleType(IntEnum):
    """DAQmx's thermocouple types."""
    B = 10047
    E = 10055
    J = 10072
    K = 10073
    N = 10077
    R = 10082
    S = 10085
    T = 10086


class CJCSource(IntEnum):
    """DAQmx's cold-junction sources."""
    BUILT_IN = 10200
    CONSTANT_USER_VALUE = 10116
    SCANNABLE_CHANNEL = 10113


class VoltageUnits(IntEnum):
    """DAQmx's voltage units."""
    VOLTS = 10348
    FROM_CUSTOM_SCALE = 10065
    FROM_TEDS = 12516


class EveryNSamplesEventType(IntEnum):
    """DAQmx's Every N Samples event types."""
    ACQUIRED_INTO_BUFFER = 1
    TRANSFERRED_FROM_BUFFER = 2


class TemperatureUnits(IntEnum):
    """DAQmx's temperature units."""
    DEG_C = 10143
    DEG_F = 10144
    K = 10325
    DEG_R = 10145


class Edge(IntEnum):
    """DAQmx's digital edges."""
    RISING = 10280
    FALLING = 10171


class LoggingMode(IntEnum):
    """DAQmx's TDMS logging modes."""
    OFF = 10231
    LOG = 15844
    LOG_AND_READ = 15842


class LoggingOperation(IntEnum):
    """DAQmx's TDMS logging file operations."""
    OPEN = 10437
    OPEN_OR_CREATE = 15846
    CREATE_OR_REPLACE = 15847
    CREATE = 15848


class Slope(IntEnum):
    """DAQmx's analog trigger slopes."""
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
    CANNOT_SET_PROPERTY_WHEN_TASK_RUNNING = -200557
    ASSOCIATED_CHANS_HAVE_CONFLICTING_PROPS = -201467
    # custom scales
    CUSTOM_SCALE_DOES_NOT_EXIST = -200378
    CUSTOM_SCALE_NAME_USED = -200356
    UNITS_NOT_FROM_CUSTOM_SCALE = -200447
    ZERO_SLOPE_LINEAR_SCALE = -200409
    PRE_SCALED_MIN_EQUAL_MAX = -200602
    SCALED_MIN_EQUAL_MAX = -200603
    NO_FORWARD_POLY_SCALE_COEFFS = -200405
    NO_REVERSE_POLY_SCALE_COEFFS = -200406
    TABLE_SCALE_NUM_PRE_SCALED_AND_SCALED_VALS_NOT_EQUAL = -200350
    FEWER_THAN_2_PRE_SCALED_VALS = -200434
    REPEATED_NUMBER_IN_PRE_SCALED_VALUES = -200598
    # cold-junction compensation
    BUILT_IN_CJC_SRC_NOT_SUPPORTED = -200576
    CJC_CHAN_NAME_MUST_BE_SET_WHEN_CJC_SRC_IS_SCANNABLE_CHAN = -201085
    CJC_CHAN_NOT_SPECD = -200360
    # events
    EVERY_N_SAMPS_ACQ_INTO_BUFFER_EVENT_ALREADY_REGISTERED = -200966
    DONE_EVENT_ALREADY_REGISTERED = -200950
    EVERY_N_SAMPS_TRANSFERRED_FROM_BUFFER_NOT_FOR_INPUT = -200965
    EVERY_N_SAMPS_EVENT_INTERVAL_ZERO_NOT_SUPPORTED = -200880
    EVERY_N_SAMPLES_EVENT_NOT_SUPPORTED_FOR_NON_BUFFERED_TASKS = -200848
    UNKNOWN = -1
