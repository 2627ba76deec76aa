"""Samples as NI's waveforms (``nitypes.waveform.AnalogWaveform``).

As nidaqmx's ``read_waveform`` returns them: t0 the absolute time of the first sample, Δt the sample
clock's period, and the channel's name and units in NI's extended properties (``NI_ChannelName``,
``NI_UnitDescription``), which is what LabVIEW and DIAdem read too. nitypes ships with nidaqmx; the
driver imports it only here, when a waveform is asked for.
"""

from __future__ import annotations

import datetime as dt
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .task import Task


def waveforms(task: Task, data: np.ndarray, first: int) -> list:
    """One AnalogWaveform per row of ``data`` (channels × scans), the first scan ``first``."""
    try:
        from nitypes.waveform import AnalogWaveform, Timing
    except ImportError as exc:  # pragma: no cover - nitypes comes with nidaqmx
        raise ImportError("waveform reads need nitypes (pip install nitypes)") from exc
    rate = task.actual_rate
    t0 = dt.datetime.fromtimestamp(task.t_wall, dt.timezone.utc) + dt.timedelta(
        seconds=first / rate)
    timing = Timing.create_with_regular_interval(dt.timedelta(seconds=1.0 / rate), t0)
    return [AnalogWaveform.from_array_1d(
        row, dtype=np.float64, timing=timing,
        extended_properties={"NI_ChannelName": c.name, "NI_UnitDescription": c.unit})
        for row, c in zip(data, task.ai_channels, strict=True)]


__all__ = ["waveforms"]
