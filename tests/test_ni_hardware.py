"""Read a real NI card named by HIL_NI_DEVICE through NI's driver (skipped otherwise).

Read-only: one voltage channel, a hundred samples, the same SampleBlock shape as the CAN
backend gives.
"""

from __future__ import annotations

import os

import pytest

DEVICE = os.environ.get("HIL_NI_DEVICE")
pytestmark = [
    pytest.mark.hardware,
    pytest.mark.skipif(not DEVICE, reason="set HIL_NI_DEVICE (e.g. Dev1) to test a real card"),
]


def test_real_card_reads_a_block() -> None:
    from drivers.ni6259 import AcquisitionType, DaqSystem

    system = DaqSystem.open("nidaqmx")
    with system.task("hil-hardware-probe") as task:
        task.ai_channels.add_ai_voltage_chan(f"{DEVICE}/ai0", min_val=-10.0, max_val=10.0)
        task.timing.cfg_samp_clk_timing(1000.0, sample_mode=AcquisitionType.FINITE,
                                        samps_per_chan=100)
        block = task.read_block(100, timeout=5.0)
    assert block.n_samples == 100 and block.channels == (f"{DEVICE}/ai0",)
