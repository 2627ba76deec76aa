"""DAQ streaming speed: the lockstep real-time factor of the full FLEA channel set.

The stand stepped at 1024 Hz, both NI-6259 cards (5 channels at 1 kHz, 2 at 20 kHz), the
virtual CAN FD bus and the driver reading every sample ten times a second (NI's advice for
continuous reads), for 30 s of stand time: once with the plant stepped on its own (the figure
the target is set for) and once inside the DMC-4030 emulator's servo loop (as a whole stand
runs); next to the raw python-can virtual-bus frame rate (64-byte FD frames, one sender, one
receiver) measured in the same run. Prints a table and, last, one JSON line.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import can

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))


def raw_bus_rate(n: int = 100_000) -> float:
    """Frames per second through a bare python-can virtual bus: the baseline."""
    tx = can.Bus(interface="virtual", channel="bench-raw", ignore_config=True)
    rx = can.Bus(interface="virtual", channel="bench-raw", ignore_config=True)
    msg = can.Message(arbitration_id=0x202, is_extended_id=False, is_fd=True,
                      bitrate_switch=True, data=bytes(64))
    t = time.perf_counter()
    for _ in range(n):
        tx.send(msg)
        rx.recv(0)
    rate = n / (time.perf_counter() - t)
    tx.shutdown()
    rx.shutdown()
    return rate


def suite_factor(seconds: float = 30.0, step: float = 0.1,
                 with_galil: bool = False) -> dict[str, float]:
    """Real-time factor of the suite; the stand is stepped by the Galil servo only if asked."""
    import math

    from rig import Rig

    from drivers.ni6259 import AcquisitionType, ThermocoupleType

    if with_galil:
        rig = Rig()
        rig.servo()
        rig.command("SB 2;OFC=0.6")
    else:  # the plant alone: the actuators driven open loop, the load coupled and pushing
        rig = Rig(open_loop=lambda t: [0.0, 2.0 * math.sin(2 * math.pi * 0.25 * t), 0.6])
        rig.stand.set_outputs(0b10)
    low = rig.daq.task("low")
    low.ai_channels.add_ai_voltage_chan("Dev1/ai0", "load_cell", min_val=-10, max_val=10)
    low.ai_channels.add_ai_thrmcpl_chan("Dev1/ai1:4", "tc", 0, 200,
                                        thermocouple_type=ThermocoupleType.T)
    low.timing.cfg_samp_clk_timing(1000.0, sample_mode=AcquisitionType.CONTINUOUS)
    high = rig.daq.task("high")
    high.ai_channels.add_ai_voltage_chan("Dev2/ai0:1", "accel", min_val=-5, max_val=5)
    high.timing.cfg_samp_clk_timing(20000.0, sample_mode=AcquisitionType.CONTINUOUS)
    low.start()
    high.start()
    samples = 0
    t0 = time.perf_counter()
    n = round(seconds / step)
    for k in range(1, n + 1):
        t = k * step
        if with_galil:
            rig.sine("B", t)
        rig.clock.sleep_until(t)
        samples += low.read_block(timeout=0).data.size + high.read_block(timeout=0).data.size
    wall = time.perf_counter() - t0
    frames = sum(c.frames_sent for c in rig.rack.cards)
    gaps = low.in_stream.gaps + high.in_stream.gaps
    rig.close()
    return {"real_time_factor": seconds / wall, "frames_per_s": frames / wall,
            "samples": samples, "gaps": gaps, "frames": frames}


def main() -> None:
    """The DAQ stream's rates against the bare bus; print the figures and one JSON line."""
    raw = raw_bus_rate()
    suite = suite_factor()
    with_galil = suite_factor(with_galil=True)
    figures = {
        "suite_real_time_factor": round(suite["real_time_factor"], 1),
        "suite_with_galil_servo_real_time_factor": round(with_galil["real_time_factor"], 1),
        "suite_frames_per_wall_s": round(suite["frames_per_s"]),
        "raw_virtual_bus_frames_per_s": round(raw),
        "frames_per_stand_s": round(suite["frames"] / 30.0),
        "bus_cap_real_time_factor": round(raw / (suite["frames"] / 30.0), 1),
        "samples_read": suite["samples"],
        "gaps": suite["gaps"],
    }
    for k, v in figures.items():
        print(f"{k:32s} {v}")
    print(json.dumps(figures))


if __name__ == "__main__":
    main()
