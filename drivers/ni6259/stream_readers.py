"""nidaqmx's stream readers: fill a preallocated (channels, samples) float64 array."""

from __future__ import annotations

import numpy as np

from .constants import READ_ALL_AVAILABLE, DAQmxErrors
from .errors import DaqError


class AnalogMultiChannelReader:
    """nidaqmx's AnalogMultiChannelReader: reads into a caller's array, channels × samples."""
    def __init__(self, in_stream) -> None:
        self._task = in_stream._task
        self.verify_array_shape = True

    def read_many_sample(self, data: np.ndarray,
                         number_of_samples_per_channel: int = READ_ALL_AVAILABLE,
                         timeout: float = 10.0) -> int:
        """Read up to the array's samples per channel into ``data``; returns the samples read."""
        _check_array(data, self._task.name)
        n_ch = self._task.number_of_channels
        n = data.shape[1] if number_of_samples_per_channel == READ_ALL_AVAILABLE else (
            number_of_samples_per_channel)
        if self.verify_array_shape and (data.ndim != 2 or data.shape[0] != n_ch
                                        or data.shape[1] < n):
            raise DaqError(f"the NumPy array is not shaped correctly: need ({n_ch}, {n})",
                           DAQmxErrors.UNKNOWN, self._task.name)
        values, _ = self._task._read_array(n, timeout)
        data[:, : values.shape[1]] = values
        return values.shape[1]

    def read_one_sample(self, data: np.ndarray, timeout: float = 10.0) -> None:
        """Read one sample per channel into ``data``."""
        values, _ = self._task._read_array(1, timeout)
        data[:] = values[:, 0]

    def read_waveforms(self, waveforms, number_of_samples_per_channel: int = READ_ALL_AVAILABLE,
                       reallocation_policy=None, timeout: float = 10.0) -> int:
        """Fill the caller's AnalogWaveforms, one per channel, data and timing."""
        if len(waveforms) != self._task.number_of_channels:
            raise DaqError(f"need {self._task.number_of_channels} waveforms, one per channel",
                           DAQmxErrors.UNKNOWN, self._task.name)
        return _fill(self._task, waveforms, number_of_samples_per_channel, timeout)


class AnalogSingleChannelReader:
    """nidaqmx's reader for a one-channel task: a (samples,) float64 array, or one float."""

    def __init__(self, in_stream) -> None:
        self._task = in_stream._task
        self.verify_array_shape = True

    def read_many_sample(self, data: np.ndarray,
                         number_of_samples_per_channel: int = READ_ALL_AVAILABLE,
                         timeout: float = 10.0) -> int:
        """Read up to ``data``'s length of a one-channel task's samples; returns how many."""
        _check_array(data, self._task.name)
        if self.verify_array_shape and (data.ndim != 1 or self._task.number_of_channels != 1):
            raise DaqError("a single-channel reader needs a one-channel task and a 1-D array",
                           DAQmxErrors.UNKNOWN, self._task.name)
        n = data.shape[0] if number_of_samples_per_channel == READ_ALL_AVAILABLE else (
            number_of_samples_per_channel)
        if n > data.shape[0]:
            raise DaqError(f"the NumPy array is not shaped correctly: need ({n},)",
                           DAQmxErrors.UNKNOWN, self._task.name)
        values, _ = self._task._read_array(n, timeout)
        data[: values.shape[1]] = values[0]
        return values.shape[1]

    def read_one_sample(self, timeout: float = 10.0) -> float:
        """Read one sample of a one-channel task."""
        values, _ = self._task._read_array(1, timeout)
        return float(values[0, 0])

    def read_waveform(self, waveform, number_of_samples_per_channel: int = READ_ALL_AVAILABLE,
                      reallocation_policy=None, timeout: float = 10.0) -> int:
        """Fill the caller's AnalogWaveform: its data, t0, Δt and NI's channel properties."""
        return _fill(self._task, [waveform], number_of_samples_per_channel, timeout)


def _fill(task, targets, n: int, timeout: float) -> int:
    """Read into preallocated waveforms (their capacity grows, as TO_GROW does)."""
    from .waveform import waveforms

    data, first = task._read_array(n, timeout)
    for target, wave in zip(targets, waveforms(task, data, first), strict=True):
        target.load_data(wave.scaled_data)
        target.timing = wave.timing
        target.extended_properties.update(wave.extended_properties)
    return data.shape[1]


def _check_array(data: np.ndarray, task: str) -> None:
    """What nidaqmx's readers require of the caller's array."""
    if data.dtype != np.float64 or not data.flags.c_contiguous or not data.flags.writeable:
        raise DaqError("the NumPy array must be float64, C-contiguous and writable",
                       DAQmxErrors.UNKNOWN, task)

