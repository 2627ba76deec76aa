"""A real NI card through NI's own ``nidaqmx`` package (extra ``[ni]``), imported lazily.

The task object is nidaqmx's; this wrapper only adds :meth:`read_block`, so the bridge gets
the same SampleBlocks from a real card as from the CAN backend.
"""

from __future__ import annotations

import time

import numpy as np

from ..streams import SampleBlock
from .constants import READ_ALL_AVAILABLE
from .errors import DaqNotFoundError


def _nidaqmx():
    try:
        import nidaqmx
    except ImportError as exc:
        raise DaqNotFoundError(
            "the nidaqmx backend needs NI's Python package and the NI-DAQmx driver: "
            "pip install 'flea-hil-bridge[ni]', then 'python -m nidaqmx installdriver'"
        ) from exc
    return nidaqmx


class NidaqmxTask:
    """nidaqmx.Task plus ``read_block``; everything else is delegated unchanged."""

    def __init__(self, new_task_name: str = "") -> None:
        nidaqmx = _nidaqmx()
        try:
            self._task = nidaqmx.Task(new_task_name)
        except nidaqmx.errors.DaqNotFoundError as exc:
            raise DaqNotFoundError(
                "NI-DAQmx (the NI driver) is not installed on this machine: "
                "run 'python -m nidaqmx installdriver' or use the CAN backend"
            ) from exc
        self._first = 0
        self._t_start: float | None = None
        self._t0 = 0.0  # the host time of the first sample (align)

    def __getattr__(self, name: str):
        # ai_channels, timing, start, read, in_stream... are nidaqmx's own. Our enums carry
        # nidaqmx's numbers, and nidaqmx accepts its enum's members built from them.
        return getattr(self._task, name)

    def __enter__(self) -> NidaqmxTask:
        return self

    def __exit__(self, *exc: object) -> None:
        self._task.close()

    def align(self, host_time: float) -> None:
        """The task started at host time ``host_time``: its blocks count from there."""
        self._t0 = host_time

    def read_block(self, number_of_samples_per_channel: int = READ_ALL_AVAILABLE,
                   timeout: float = 10.0) -> SampleBlock:
        if self._t_start is None:
            self._t_start = time.monotonic()
        data = np.atleast_2d(np.asarray(
            self._task.read(number_of_samples_per_channel=number_of_samples_per_channel,
                            timeout=timeout), dtype=float))
        rate = float(self._task.timing.samp_clk_rate)
        names = tuple(self._task.channel_names)
        units = tuple("V" for _ in names)
        block = SampleBlock(self._task.name, self._t0 + self._first / rate, rate, names, units,
                            np.ascontiguousarray(data.T))
        self._first += data.shape[1]
        return block
