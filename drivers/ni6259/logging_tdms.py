"""DAQmx's own TDMS logging (``task.in_stream.configure_logging``), as NI-DAQmx writes it.

One group per task (the group name, or the task's), one channel per task channel with its waveform
properties, every sample logged as it is acquired (``LOG``) or as it is read (``LOG_AND_READ``).
npTDMS, LabVIEW and DIAdem read the file like one DAQmx wrote.
"""

from __future__ import annotations

from datetime import datetime, timezone
from pathlib import Path

import numpy as np
from nptdms import ChannelObject, GroupObject, RootObject, TdmsWriter

from .constants import DAQmxErrors, LoggingMode, LoggingOperation
from .errors import DaqError


class TdmsLog:
    """The file one task logs to, opened at the task's start and closed at its stop."""

    def __init__(self, path: str | Path, mode: LoggingMode, group: str,
                 operation: LoggingOperation, task_name: str) -> None:
        self.path = Path(path)
        self.mode = LoggingMode(mode)
        self.group = group or task_name
        self.operation = LoggingOperation(operation)
        self._task_name = task_name
        self._writer: TdmsWriter | None = None
        self._samples = 0

    def open(self, channels: list[str], units: list[str], rate: float, t0: float) -> None:
        """Start logging ``channels`` at ``rate`` from host time ``t0`` into the TDMS file."""
        exists = self.path.exists()
        if self.operation == LoggingOperation.OPEN and not exists:
            raise DaqError(f"{self.path}: the TDMS file to log to does not exist",
                           DAQmxErrors.INVALID_ATTRIBUTE_VALUE, self._task_name)
        if self.operation == LoggingOperation.CREATE and exists:
            raise DaqError(f"{self.path}: the TDMS file to log to exists already",
                           DAQmxErrors.INVALID_ATTRIBUTE_VALUE, self._task_name)
        append = exists and self.operation in (LoggingOperation.OPEN,
                                               LoggingOperation.OPEN_OR_CREATE)
        self._writer = TdmsWriter(str(self.path), mode="a" if append else "w")
        self._writer.__enter__()
        start = datetime.now(timezone.utc).replace(tzinfo=None)
        self._channels, self._samples = channels, 0
        self._props = [{"NI_ChannelName": c, "unit_string": u, "NI_UnitDescription": u,
                        "wf_increment": 1.0 / rate, "wf_start_offset": t0,
                        "wf_start_time": np.datetime64(start, "us")}
                       for c, u in zip(channels, units, strict=True)]
        self._writer.write_segment([RootObject({"name": self.path.stem}),
                                    GroupObject(self.group, {})])

    def write(self, data: np.ndarray) -> None:
        """``data`` is channels × samples, in the channels' units."""
        if self._writer is None or data.shape[1] == 0:
            return
        self._samples += data.shape[1]
        self._writer.write_segment([
            ChannelObject(self.group, name, np.ascontiguousarray(data[j]),
                          {**props, "wf_samples": self._samples})
            for j, (name, props) in enumerate(zip(self._channels, self._props, strict=True))])

    def close(self) -> None:
        """Close the TDMS file."""
        if self._writer is not None:
            self._writer.__exit__(None, None, None)
            self._writer = None
