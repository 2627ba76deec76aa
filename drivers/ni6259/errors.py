"""nidaqmx-shaped errors: a code from DAQmxErrors, the task name, and samples read."""

from __future__ import annotations

from ..errors import DeviceError, StandError
from .constants import DAQmxErrors


class Error(StandError):
    """Root of the DAQ driver's errors (nidaqmx's ``errors.Error``)."""


class DaqError(Error, DeviceError):
    """A DAQmx error: its code and type, as nidaqmx's DaqError carries them."""
    def __init__(self, message: str, error_code: int, task_name: str = "") -> None:
        self.error_code = error_code
        try:
            self.error_type = DAQmxErrors(error_code)
        except ValueError:
            self.error_type = DAQmxErrors.UNKNOWN
        self.task_name = task_name
        text = message
        if task_name:
            text += f"\nTask Name: {task_name}"
        super().__init__(f"{text}\nStatus Code: {error_code}")


class DaqReadError(DaqError):
    """A failed read, with the samples per channel it did read (nidaqmx's DaqReadError)."""
    def __init__(self, message: str, error_code: int, samps_per_chan_read: int,
                 task_name: str = "") -> None:
        self.samps_per_chan_read = samps_per_chan_read
        super().__init__(message, error_code, task_name)


class DaqNotFoundError(Error, DeviceError):
    """The NI-DAQmx driver (for a real card) is not installed."""


class DaqWarning(Warning):
    """Something the caller should know that did not stop the read (nidaqmx's warnings)."""


class DaqGapWarning(DaqWarning):
    """Frames were lost or arrived too late: the samples in the gap read as NaN."""
