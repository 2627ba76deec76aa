"""The NI-DAQmx gRPC path against the CAN path, on the same cards and the same samples.

Dev2 (the 20 kHz card, both accelerometers) is acquired continuously in lockstep: the stand is
stepped by one chunk's time (2 000 scans, 0.1 s), then the chunk is read — once by the
project's driver on the CAN bus and once by unmodified nidaqmx through the gRPC service (which
reads it with that driver). Reported: samples per wall second each path delivers (stepping
included, the same in both), the gRPC path as a ratio of the CAN path, and both as real-time
factors of the 40 000 samples a second the card makes. Prints a table and, last, one JSON
line.
"""

from __future__ import annotations

import json
import time

import grpc
import nidaqmx
from nidaqmx.constants import AcquisitionType
from nidaqmx.grpc_session_options import GrpcSessionOptions

from drivers.clock import LockstepClock
from drivers.ni6259 import DaqSystem
from drivers.ni6259.grpc_server import DaqmxGrpcServer
from drivers.ni6259.system import CanDevices, open_bus
from emulators.stand import EmulatedStand

RATE = 20_000.0
CHUNK = 2_000
SECONDS = 5.0


def _stand() -> tuple[EmulatedStand, LockstepClock]:
    stand = EmulatedStand(0, galil=None)
    clock = LockstepClock()
    stand.attach(clock)
    return stand, clock


def _read_for(task, clock: LockstepClock) -> float:
    """Samples per wall second of 5 s read through ``task`` in lockstep.

    The task is configured with either API (the calls are the same), then stepped and read.
    """
    task.ai_channels.add_ai_voltage_chan("Dev2/ai0:1", min_val=-10, max_val=10)
    task.timing.cfg_samp_clk_timing(RATE, sample_mode=AcquisitionType.CONTINUOUS,
                                    samps_per_chan=200_000)
    task.start()
    n, t = 0, time.perf_counter()
    while n < SECONDS * RATE:
        clock.advance(CHUNK / RATE)
        n += len(task.read(-1, timeout=30.0)[0])  # READ_ALL_AVAILABLE
    elapsed = time.perf_counter() - t
    task.stop()
    return 2 * n / elapsed


def can_path() -> float:
    """Samples per wall second read through the project's CAN task."""
    stand, clock = _stand()
    try:
        with DaqSystem.open("can", channel=stand.channel) as daq:
            task = daq.task("bench")
            try:
                return _read_for(task, clock)
            finally:
                task.close()
    finally:
        stand.close()


def grpc_path() -> float:
    """Samples per wall second read through nidaqmx over NI's gRPC protocol."""
    stand, clock = _stand()
    devices = CanDevices(open_bus("virtual", stand.channel))
    server = DaqmxGrpcServer(devices)
    channel = grpc.insecure_channel(server.address)
    try:
        with nidaqmx.Task(grpc_options=GrpcSessionOptions(channel, "")) as task:
            return _read_for(task, clock)
    finally:
        channel.close()
        server.close()
        devices.close()
        stand.close()


def main() -> None:
    """Both DAQ paths and their ratio; print the figures and one JSON line."""
    can_rate = can_path()
    grpc_rate = grpc_path()
    result = {
        "can_samples_per_s": round(can_rate),
        "grpc_samples_per_s": round(grpc_rate),
        "grpc_to_can_ratio": round(grpc_rate / can_rate, 3),
        "can_real_time_factor": round(can_rate / (2 * RATE), 2),
        "grpc_real_time_factor": round(grpc_rate / (2 * RATE), 2),
    }
    for key, value in result.items():
        print(f"{key:28s} {value}")
    print(json.dumps(result))


if __name__ == "__main__":
    main()
