"""A real NI card through NI's own ``nidaqmx`` package (extra ``[ni]``), imported lazily.

The task object is nidaqmx's; this wrapper only adds :meth:`read_block`, so the bridge gets
the same SampleBlocks from a real card as from the CAN backend.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from ..streams import SampleBlock
from .constants import READ_ALL_AVAILABLE
from .errors import DaqNotFoundError


def _nidaqmx(grpc: bool = False):
    try:
        import nidaqmx

        if grpc:
            import grpc as _grpc  # noqa: F401 - only to fail here with the hint
    except ImportError as exc:
        hint = ("pip install 'flea-hil-bridge[grpc]'" if grpc else
                "pip install 'flea-hil-bridge[ni]', then 'python -m nidaqmx installdriver'")
        raise DaqNotFoundError(f"the nidaqmx backend needs NI's Python package: {hint}") from exc
    return nidaqmx


class NidaqmxTask:
    """nidaqmx.Task plus ``read_block``; everything else is delegated unchanged."""

    def __init__(self, new_task_name: str = "", grpc: str | None = None) -> None:
        nidaqmx = _nidaqmx(grpc=grpc is not None)
        self._channel = None
        try:
            if grpc is None:
                self._task = nidaqmx.Task(new_task_name)
            else:  # cards behind NI's gRPC Device Server: the same nidaqmx, no local driver
                import grpc as grpc_lib
                from nidaqmx.grpc_session_options import GrpcSessionOptions

                self._channel = grpc_lib.insecure_channel(grpc)
                self._task = nidaqmx.Task(new_task_name, grpc_options=GrpcSessionOptions(
                    self._channel, new_task_name))
        except nidaqmx.errors.DaqNotFoundError as exc:
            raise DaqNotFoundError(
                "NI-DAQmx (the NI driver) is not installed on this machine: "
                "run 'python -m nidaqmx installdriver' or use the CAN backend"
            ) from exc
        self._first = 0
        self._t_start: float | None = None
        self._t0 = 0.0  # the host time of the first sample (align)
        self._unit_cache: tuple[str, ...] | None = None
        self._layout_cache: tuple[float, tuple[str, ...], Any] | None = None

    def __getattr__(self, name: str):
        # ai_channels, timing, start, read, in_stream... are nidaqmx's own. Our enums carry
        # nidaqmx's numbers, and nidaqmx accepts its enum's members built from them.
        return getattr(self._task, name)

    def __enter__(self) -> NidaqmxTask:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Close the NI-DAQmx task and the gRPC channel it uses."""
        try:
            self._task.close()
        finally:
            if self._channel is not None:
                self._channel.close()
                self._channel = None

    def _units(self) -> tuple[str, ...]:
        """Each channel's unit as a SampleBlock names it.

        °C, °F, K, °R for thermocouples (their temperature units), V for the rest.
        """
        if self._unit_cache is None:
            names = {10143: "degC", 10144: "degF", 10325: "K", 10145: "degR"}
            units = []
            for channel in self._task.ai_channels:
                if channel.ai_meas_type.value == 10303:  # TEMPERATURE_THERMOCOUPLE
                    units.append(names.get(channel.ai_temp_units.value, "degC"))
                else:
                    units.append("V")
            self._unit_cache = tuple(units)
        return self._unit_cache

    def align(self, host_time: float) -> None:
        """The task started at host time ``host_time``: its blocks count from there."""
        self._t0 = host_time

    def _layout(self) -> tuple[float, tuple[str, ...], Any]:
        """Rate, channel names and a stream reader, asked of the task once.

        They cannot change while it runs, and each question is a round trip to a remote device
        server.
        """
        if self._layout_cache is None:
            from nidaqmx.stream_readers import AnalogMultiChannelReader

            reader = AnalogMultiChannelReader(self._task.in_stream)
            reader.verify_array_shape = False  # the shape is ours; asking costs round trips
            self._layout_cache = (float(self._task.timing.samp_clk_rate),
                                  tuple(self._task.channel_names), reader)
        return self._layout_cache

    def read_block(self, number_of_samples_per_channel: int = READ_ALL_AVAILABLE,
                   timeout: float = 10.0) -> SampleBlock:
        """What is there (or ``number_of_samples_per_channel`` scans) as a SampleBlock.

        Two calls into NI-DAQmx (samples available, one read into our array) where ``task.read``
        makes eight, which over gRPC is most of a 10 ms control cycle.
        """
        if self._t_start is None:
            self._t_start = time.monotonic()
        rate, names, reader = self._layout()
        n = number_of_samples_per_channel
        if n == READ_ALL_AVAILABLE:
            n = int(self._task.in_stream.avail_samp_per_chan)
        data = np.zeros((len(names), max(n, 0)))
        if n > 0:
            got = reader.read_many_sample(data, number_of_samples_per_channel=n,
                                          timeout=timeout)
            data = data[:, :got]
        block = SampleBlock(self._task.name, self._t0 + self._first / rate, rate, names,
                            self._units(), np.ascontiguousarray(data.T))
        self._first += data.shape[1]
        return block
