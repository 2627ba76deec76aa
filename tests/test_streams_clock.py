"""SampleBlock and the two clocks."""

from __future__ import annotations

import time

import numpy as np
import pytest

from drivers.clock import LockstepClock, RealTimeClock
from drivers.streams import SampleBlock, concatenate


def block(t0: float, n: int) -> SampleBlock:
    data = np.arange(2 * n).reshape(n, 2) * 1.0
    return SampleBlock("daq", t0, 1000.0, ("a", "b"), ("V", "N"), data)


def test_sample_block_times_and_columns() -> None:
    b = block(1.0, 4)
    assert b.n_samples == 4
    assert np.allclose(b.times(), [1.0, 1.001, 1.002, 1.003])
    assert list(b.column("b")) == [1.0, 3.0, 5.0, 7.0]
    with pytest.raises(KeyError):
        b.column("c")
    assert b.same_as(block(1.0, 4)) and not b.same_as(block(1.001, 4))


def test_sample_block_validates_shape() -> None:
    with pytest.raises(ValueError):
        SampleBlock("x", 0.0, 10.0, ("a",), ("V",), np.zeros((3, 2)))
    with pytest.raises(ValueError):
        SampleBlock("x", 0.0, None, ("a",), ("V",), np.zeros((3, 1)))


def test_concatenate() -> None:
    joined = concatenate([block(0.0, 3), block(0.003, 2)])
    assert joined.n_samples == 5 and joined.rate == 1000.0


class Recorder:
    def __init__(self) -> None:
        self.calls: list[float] = []

    def advance_to(self, t: float) -> None:
        self.calls.append(t)


def test_lockstep_clock_steps_devices_and_never_goes_back() -> None:
    clock = LockstepClock()
    dev = Recorder()
    clock.attach(dev)
    clock.sleep_until(0.5)
    clock.advance(0.25)
    clock.sleep_until(0.1)
    assert dev.calls == [0.5, 0.75]
    assert clock.now() == 0.75


def test_realtime_clock_sleeps_until() -> None:
    clock = RealTimeClock(speed=10.0)
    start = time.monotonic()
    clock.sleep_until(0.5)  # 0.05 s of wall time at 10×
    assert clock.now() >= 0.5
    assert time.monotonic() - start < 2.0
