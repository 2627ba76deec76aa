"""What the bridge asks of a DAQ task, met by both backends.

The CAN task (:class:`drivers.ni6259.task.Task`) and NI's own through
:class:`drivers.ni6259.nidaqmx_backend.NidaqmxTask`.

The channel and timing set-up is nidaqmx's own shape (``ai_channels.add_ai_…``,
``timing.cfg_samp_clk_timing``); beyond it the bridge needs a task to start, to give its
samples as :class:`~drivers.streams.SampleBlock` on the host's time base, and to close.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from ..streams import SampleBlock
from .constants import READ_ALL_AVAILABLE


@runtime_checkable
class DaqTask(Protocol):
    """What the bridge asks of a DAQ task, whichever backend meets it."""
    name: str

    def start(self) -> None:
        """Start the acquisition (its first sample is taken now)."""
        ...

    def align(self, host_time: float) -> None:
        """The task started at host time ``host_time``: count its blocks' times from there."""
        ...

    def read_block(self, number_of_samples_per_channel: int = READ_ALL_AVAILABLE,
                   timeout: float = 10.0) -> SampleBlock:
        """The samples acquired since the last read, as one block."""
        ...

    def close(self) -> None:
        """Stop the acquisition and free the device."""
        ...
