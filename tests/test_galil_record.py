"""The 190-byte data record: QR against commands at one lockstep instant, DR over UDP."""

from __future__ import annotations

import time

import numpy as np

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


def test_dr_block_columns_match_the_decoded_records() -> None:
    """The batch decoder of DR blocks gives what decoding each record on its own gives."""
    import numpy as np

    from drivers.galil.datarecord_stream import records_to_block
    from drivers.galil.record import AxisRecord, DataRecord

    rng = np.random.default_rng(3)
    records = []
    for k in range(7):  # sample numbers across the 16-bit wrap
        rec = DataRecord(sample_number=(65530 + 2 * k) & 0xFFFF)
        rec.inputs[0], rec.outputs[0] = int(rng.integers(256)), int(rng.integers(256))
        for letter in "ABC":
            v = [int(x) for x in rng.integers(-2**31, 2**31 - 1, 6)]
            rec.axes[letter] = AxisRecord(
                status=int(rng.integers(65536)), switches=int(rng.integers(256)),
                stop_code=int(rng.integers(256)), reference_position=v[0],
                motor_position=v[1], position_error=v[2], aux_position=v[3],
                velocity_x64=v[4], torque_code=int(rng.integers(-32768, 32768)),
                analog_code=int(rng.integers(-32768, 32768)), user_variable=v[5])
        records.append(rec)
    block = records_to_block(records, 1 / 1024, first_sample=65528)
    assert list(block.column("sample")) == [65530 + 2 * k for k in range(7)]
    for rec, row in zip(records, block.data, strict=True):
        decoded = decode_record(rec.pack())
        assert row[1] == decoded.inputs[0] and row[2] == decoded.outputs[0]
        for letter in "ABC":
            ax = decoded.axes[letter]
            got = dict(zip(block.channels, row, strict=True))
            assert got[f"{letter}.reference_position"] == ax.reference_position
            assert got[f"{letter}.motor_position"] == ax.motor_position
            assert got[f"{letter}.position_error"] == ax.position_error
            assert got[f"{letter}.velocity"] == ax.velocity
            assert got[f"{letter}.torque"] == ax.torque
            assert got[f"{letter}.analog_in"] == ax.analog_in
            assert got[f"{letter}.switches"] == ax.switches
            assert got[f"{letter}.stop_code"] == ax.stop_code


def test_dr_stream_counts_a_bad_datagram_and_keeps_the_rest(galil: Galil, controller,
                                                             clock) -> None:
    """Garbage on the DR handle is counted, never decoded, and the records around it stay.

    In lockstep every record the servo has sent is in the block read right after the
    step: ``read_block`` drains the socket itself, so no waiting is needed.
    """
    galil.servo_here("A")
    with galil.data_record_stream(samples=2) as stream:
        clock.advance(0.05)
        port = controller.handles[controller.dr_handle]
        port.push(b"\x87\x07\x20\x00 not a data record")  # says 32 bytes, and is not one
        port.push(b"\x01\x02")
        clock.advance(0.05)
        block = stream.read_block()
        assert stream.bad == 2
        assert stream.lost == 0
    assert block is not None
    samples = block.column("sample")
    assert (np.diff(samples) == 2).all()
    assert samples[-1] == int(clock.now() * 1024) // 2 * 2


def test_dr_record_bytes_are_the_codecs_at_every_state() -> None:
    """The compiled DR packer and the codec's ``DataRecord.pack`` (what QR sends) give the
    same 190 bytes through a move, a stop, a limit, an abort and motor-off, with a user
    variable, an output and a handle in the record (the built-in plant has no noise)."""
    from emulators.galil import DMC4030, Port
    from emulators.galil.plant import BuiltinAxisPlant

    plant = BuiltinAxisPlant()
    plant.configure(1, forward_limit=3000)
    ctl = DMC4030(plant=plant)
    port = Port("tcp")
    ctl.open_handle(port)
    script = ["SH", "ZAA=-7;ZAC=123456", "SB1", "PRA=4000;PRB=8000;JGC=-20000",
              "BGA;BGB;BGC", "", "", "STA", "", "AB", "", "MO", ""]
    t = 0.0
    for line in script:
        if line:
            assert not ctl.receive(f"{line}\r".encode(), port).endswith(b"?"), line
        for _ in range(4):
            t += 0.013
            ctl.advance_to(t)
            assert ctl.full_record() == ctl.data_record().pack(), (line, t)
