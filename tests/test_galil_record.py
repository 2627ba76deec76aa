"""The 190-byte data record: QR against commands at one lockstep instant, DR over UDP."""

from __future__ import annotations

import time

from drivers.galil import Galil
from drivers.galil.record import decode_record, record_size


def test_record_header_and_size(galil: Galil, controller) -> None:
    raw = controller.data_record().pack()
    assert len(raw) == 190 == record_size(3)
    assert raw[:4] == bytes([0x87, 0x07, 0xBE, 0x00])
    assert decode_record(raw).axes.keys() == {"A", "B", "C"}


def test_qr_agrees_with_commands_at_the_same_instant(galil: Galil, clock) -> None:
    galil.servo_here()
    galil.command("SB 3;OE 1")
    galil.move_absolute("A", 30000, speed=60000)
    galil.jog("B", -20000)
    clock.advance(0.37)  # mid-move: nothing is at rest
    rec = galil.data_record()
    sample = int(galil.number("MG TIME"))
    assert rec.sample_number == sample & 0xFFFF
    assert rec.inputs[0] == int(galil.number("TI"))
    assert rec.outputs[0] == galil.outputs() == 0b100
    assert rec.error_code == int(galil.number("MG _TC"))
    for letter in "ABC":
        ax = rec.axes[letter]
        assert ax.reference_position == galil.reference_position(letter)
        assert ax.motor_position == galil.position(letter)
        assert ax.position_error == galil.error(letter)
        assert ax.aux_position == int(galil.number(f"TD{letter}"))
        assert abs(ax.velocity - galil.velocity(letter)) <= 1
        assert abs(ax.torque - galil.torque(letter)) <= 10 / 32768 + 1e-4
        assert ax.stop_code == galil.stop_code(letter)
        ts = int(galil.number(f"TS{letter}"))
        assert bool(ax.status & 0x8000) == bool(ts & 0x80) == galil.moving(letter)
        assert bool(ax.status & 0x0001) == bool(ts & 0x20) == bool(galil.number(f"MG _MO{letter}"))
        assert bool(ax.switches & 0x08) == bool(ts & 0x08)
        assert bool(ax.switches & 0x04) == bool(ts & 0x04)
        assert abs(ax.analog_in - galil.analog_in("ABC".index(letter) + 1)) < 1e-3
    assert rec.axes["A"].status & 0x6000 == 0x6000  # PA mode
    assert rec.axes["B"].status & 0x0080  # moving in the negative direction
    assert rec.axes["C"].status & 0x8000 == 0


def test_qr_block_selection(controller) -> None:
    from emulators.galil import LocalLink

    reply = LocalLink(controller).command("QR AI")
    assert reply.endswith(b":")
    raw = reply[:-1]
    assert len(raw) == 4 + 52 + 36
    assert raw[0] == 0x84 and raw[1] == 0x01
    rec = decode_record(raw)
    assert rec.has_general and not rec.has_s and not rec.has_t and list(rec.axes) == ["A"]


def test_dr_stream_loses_nothing(galil: Galil, clock) -> None:
    galil.servo_here("A")
    galil.jog("A", 10000)
    with galil.data_record_stream(samples=2) as stream:
        for _ in range(20):
            clock.advance(0.05)
        deadline = time.monotonic() + 2.0
        expected = int(clock.now() * 1024) // 2
        while stream.received < expected - 30 and time.monotonic() < deadline:
            time.sleep(0.01)
        time.sleep(0.05)
        block = stream.read_block()
    assert block is not None
    assert stream.lost == 0
    samples = block.column("sample")
    assert (samples[1:] - samples[:-1] == 2).all()
    assert block.n_samples >= expected - 30
    pos = block.column("A.motor_position")
    assert pos[-1] > pos[0]  # the record follows the moving axis
