"""nidaqmx's stream readers: fill a preallocated (channels, samples) float64 array."""

from __future__ import annotations

import numpy as np

from .constants import READ_ALL_AVAILABLE, DAQmxErrors
from .errors import DaqError


class AnalogMultiChannelReader:
    def __init__(self, in_stream) -> None:
        self._task = in_stream._task
        self.verify_array_shape = True

    def read_many_sample(self, data: np.ndarray,
                         number_of_samples_per_channel: int = READ_ALL_AVAILABLE,
                         timeout: float = 10.0) -> int:
        if data.dtype != np.float64 or not data.flags.c_contiguous or not data.flags.writeable:
            raise DaqError("the NumPy array must be float64, C-contiguous and writable",
                           DAQmxErrors.UNKNOWN, self._task.name)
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
        values, _ = self._task._read_array(1, timeout)
        data[:] = values[:, 0]
