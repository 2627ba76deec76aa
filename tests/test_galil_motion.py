"""Driving an axis through the driver over TCP, in lockstep: moves, jog, limits, OE."""

from __future__ import annotations

import pytest

from drivers.galil import Galil, GalilCommandError


def settle(clock, galil: Galil, axis: str = "A", timeout: float = 10.0) -> None:
    galil.wait_motion_complete(axis, timeout=30.0, sleep=lambda s: clock.advance(0.01))


def test_absolute_move_reaches_target(galil: Galil, clock) -> None:
    galil.servo_here("A")
    galil.command("ACA=512000;DCA=512000;SPA=50000")
    galil.move_absolute("A", 20000)
    assert galil.moving("A")
    clock.advance(0.05)
    assert 0 < galil.position("A") < 20000
    settle(clock, galil)
    clock.advance(0.3)  # let the servo settle after the profile ends
    assert galil.stop_code("A") == 1
    assert abs(galil.position("A") - 20000) <= 2  # the servo's steady-state error
    assert galil.reference_position("A") == 20000
    assert abs(galil.error("A")) <= 2


def test_relative_move_repeats_distance(galil: Galil, clock) -> None:
    galil.servo_here()
    galil.move_relative("B", -3000)
    settle(clock, galil, "B")
    galil.begin("B")  # a second BG repeats the last PR distance
    settle(clock, galil, "B")
    clock.advance(0.3)
    assert abs(galil.position("B") + 6000) <= 2


def test_jog_then_stop(galil: Galil, clock) -> None:
    galil.servo_here("A")
    galil.jog("A", 40000)
    clock.advance(1.0)
    assert galil.stop_code("A") == 0
    assert abs(galil.velocity("A") - 40000) < 400
    galil.stop("A")
    assert galil.stop_code("A") == 4
    settle(clock, galil)
    clock.advance(0.3)
    assert galil.stop_code("A") == 4
    assert abs(galil.velocity("A")) < 50


def test_forward_limit_stops_motion_and_blocks_begin(galil: Galil, clock, controller) -> None:
    controller.plant.configure(0, forward_limit=8000)
    galil.servo_here("A")
    galil.jog("A", 30000)
    settle(clock, galil)
    assert galil.stop_code("A") == 2
    assert galil.number("MG _LFA") == 0  # forward motion blocked
    with pytest.raises(GalilCommandError) as err:
        galil.jog("A", 10000)
    assert err.value.code == 22
    galil.jog("A", -10000)  # away from the active limit is allowed
    clock.advance(0.5)
    galil.stop("A")
    settle(clock, galil)
    assert galil.position("A") < 8000


def test_soft_limit_fl(galil: Galil, clock) -> None:
    galil.command("FLA=5000")
    galil.servo_here("A")
    with pytest.raises(GalilCommandError) as err:
        galil.move_absolute("A", 6000)
    assert err.value.code == 22
    galil.jog("A", 20000)
    settle(clock, galil)
    assert galil.stop_code("A") == 2


def test_off_on_error_turns_motor_off(galil: Galil, clock) -> None:
    galil.command("OEA=1;ERA=100;TLA=0.05")  # too little torque to follow the profile
    galil.servo_here("A")
    galil.move_relative("A", 50000, speed=100000)
    clock.advance(1.0)
    assert galil.stop_code("A") == 8
    assert galil.number("MG _MOA") == 1
    assert not galil.moving("A")
    with pytest.raises(GalilCommandError) as err:
        galil.begin("A")
    assert err.value.code == 20


def test_abort_stops_at_once(galil: Galil, clock) -> None:
    galil.servo_here()
    galil.jog("C", 50000)
    clock.advance(0.5)
    galil.abort()
    assert galil.stop_code("C") == 7
    assert not galil.moving("C")


def test_position_tracking_follows_new_targets(galil: Galil, clock) -> None:
    galil.servo_here("A")
    galil.command("PTA=1")
    for target in (1000, 3000, -2000):
        galil.command(f"PAA={target}")
        clock.advance(0.6)
        assert abs(galil.position("A") - target) <= 3
    galil.stop("A")
    settle(clock, galil)
    assert galil.number("MG _PTA") == 0


def test_s_curve_takes_longer_than_trapezoid(galil: Galil, clock) -> None:
    def duration(it: float) -> float:
        galil.command(f"IT {it}")
        galil.servo_here("A")
        start = clock.now()
        galil.move_relative("A", 10000)
        settle(clock, galil)
        return clock.now() - start

    assert duration(0.05) > duration(1.0)


def test_homing_defines_zero(galil: Galil, clock) -> None:
    galil.servo_here("A")
    galil.command("DPA=-5000")  # home input is active below 0 on the built-in plant
    galil.command("HMA;BGA")
    settle(clock, galil)
    assert galil.stop_code("A") == 10
    assert abs(galil.position("A")) <= 2
