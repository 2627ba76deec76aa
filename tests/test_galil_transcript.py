"""The manual's command/reply examples, exact bytes on the wire, over TCP and over the pty.

Each exchange cites the digest section it comes from (shared/reference/galil-dmc40x0.md).
Where the digest lists conflicting examples (§9), the emulator's choice is the one written
here: every number has a sign column, multi-axis values are joined by ``,`` (so positives
read ``, 0`` and negatives ``,-10``), gains print two decimals, TC1 is ``code text``.
"""

from __future__ import annotations

import select
import socket
import time

import pytest
import serial

# (bytes sent, exact bytes expected back); the sequence starts from power-up.
TRANSCRIPT: list[tuple[bytes, bytes]] = [
    (b"\x12\x16\r", b"DMC4030 Rev 1.2h\r\n:"),  # §1.3 ^R^V, §8
    (b"bg\r", b"?"),  # §1.3 lower case rejected
    (b"TC1\r", b"1 Unrecognized command\r\n:"),  # §1.6
    (b"TC\r", b" 0\r\n:"),  # §1.6 reading TC clears it
    (b"GX32\r", b"?"),  # §1.6 unknown command
    (b"MG _TC\r", b" 1.0000\r\n:"),  # §1.6 the operand does not clear
    (b"MG _TC\r", b" 1.0000\r\n:"),
    (b"TC\r", b" 1\r\n:"),
    (b"_TPA\r", b"?"),  # §1.3 an operand alone is not a command
    (b"KP ?\r", b" 6.00\r\n:"),  # §1.5 gains, default KP 6
    (b"KPA=10\r", b":"),  # §2.1 single-axis assignment
    (b"KP ?\r", b" 10.00\r\n:"),  # §1.5 (^R^S example)
    (b"TL ?\r", b" 9.9982\r\n:"),  # §8 default TL
    (b"MG 1+2*3\r", b" 9.0000\r\n:"),  # §2.1 strictly left to right
    (b"MG (1+2)*3\r", b" 9.0000\r\n:"),
    (b"MG 2+(2*3)\r", b" 8.0000\r\n:"),
    (b"DM MyArray[1000]\r", b":"),  # §1.5 (CR DM example)
    (
        b'MG "MyArray contains",MyArray[-1]," elements"\r',
        b"MyArray contains 1000.0000 elements\r\n:",
    ),
    (b"DM arr[3];arr[1]=1;arr[2]=2\r", b":::"),  # §1.4 one terminator per command
    (b"MG arr[0],arr[1],arr[2]\r", b" 0.0000 1.0000 2.0000\r\n:"),  # §1.5 MG items
    (b"V1=15\r", b":"),  # §1.5 variables follow VF
    (b"V1=?\r", b" 15.0000\r\n:"),
    (b"LZ0\r", b":"),  # §1.5 LZ0 shows leading zeros
    (b"MG 21645\r", b" 0000021645.0000\r\n:"),
    (b"LZ1\r", b":"),
    (b"QZ\r", b" 3, 52, 26, 36\r\n:"),  # §3.1 DMC-4030 record geometry
    (b"TP\r", b" 0, 0, 0\r\n:"),  # §2.2 TP all axes
    (b"PA 400,-600,500\r", b":"),  # §2.2 PA positional form
    (b"PA ?,?,?\r", b" 400,-600, 500\r\n:"),
    (b"PA ,?\r", b"-600\r\n:"),  # §2.1 query one axis by position
    (b"PR 100,200,300\r", b":"),  # §2.2 PR
    (b"PR ?,?,?\r", b" 100, 200, 300\r\n:"),
    (b"DP 0,100,200\r", b":"),  # §2.2 DP example
    (b"DP ,-50000\r", b":"),
    (b"DP ?,?,?\r", b" 0,-50000, 200\r\n:"),
    (b"TPB\r", b"-50000\r\n:"),
    (b"PF-6.0\r", b":"),  # §1.5 negative PF prints hex
    (b"TP\r", b"$000000,$FF3CB0,$0000C8\r\n:"),
    (b"PF10.0\r", b":"),
    (b"ER 200,1000,400\r", b":"),  # §2.2 ER example
    (b"ER ?,?,?\r", b" 200, 1000, 400\r\n:"),
    (b"TL 1,5,9\r", b":"),  # §2.2 TL example
    (b"TL ?,?,?\r", b" 1.0000, 5.0000, 9.0000\r\n:"),
    (b"KD 12,14,8\r", b":"),  # §2.2 KD example
    (b"KDC=?\r", b" 8.00\r\n:"),
    (b"LD 3,1,3\r", b":"),  # §2.2 LD example
    (b"LD*=?\r", b" 3, 1, 3\r\n:"),
    (b"LD 0,0,0\r", b":"),
    (b"OE 1\r", b":"),  # §2.2 OE
    (b"MG _OEA\r", b" 1.0000\r\n:"),
    (b"IT 0.8\r", b":"),  # §2.2 IT
    (b"IT ?\r", b" 0.8000\r\n:"),
    (b"IT 1\r", b":"),
    (b"SP 25001\r", b":"),  # §2.2 SP resolution 2
    (b"SP ?\r", b" 25000\r\n:"),
    (b"SPA=-5000\r", b":"),  # §2.2 negative SP → absolute value
    (b"MG _SPA\r", b" 5000.0000\r\n:"),
    (b"AC 256001\r", b":"),  # §2.2 AC rounds down to a multiple of 1024
    (b"AC ?\r", b" 256000\r\n:"),
    (b"TM ?\r", b" 1000\r\n:"),  # §2.2 TM default
    (b"MG _BV\r", b" 3.0000\r\n:"),  # §8 _BV = 3 axes
    (b"MG{Z10.0}_BV\r", b"3\r\n:"),  # §5.1 EPICS's MG{Z10.0}
    (b"MG (_BGA=0)\r", b" 1.0000\r\n:"),  # §2.1 gclib GMotionComplete
    (b"SB 1\r", b":"),  # §2.2 SB/CB and @OUT[] (SOCS brakes)
    (b"MG @OUT[1]\r", b" 1.0000\r\n:"),
    (b"CB 1\r", b":"),
    (b"MG @OUT[1]\r", b" 0.0000\r\n:"),
    (b"OP 255\r", b":"),
    (b"MG _OP0\r", b" 255.0000\r\n:"),
    (b'MG "a;b"\r', b"a;b\r\n:"),  # §1.3 ; inside quotes is text
    (b"KP 1024\r", b"?"),  # §2.1 out of range → TC 6
    (b"TC\r", b" 6\r\n:"),
    (b"MOB;BGB\r", b":?"),  # §5.2 BG with the motor off → TC 20
    (b"TC1\r", b"20 Begin not valid with motor off\r\n:"),
    (b"SH\r", b":"),  # §5.2 SH before moving
    (b"JG10000;BGA;SCA\r", b":: 0\r\n:"),  # §2.2 SC example
    (b"BGA\r", b"?"),  # §5.2 BG while running → TC 21
    (b"TC\r", b" 21\r\n:"),
    (b"PAA=5\r", b"?"),  # §5.2 PA while moving → TC 7
    (b"TC1\r", b"7 Command not valid while running\r\n:"),
    (b"STA;SCA\r", b": 4\r\n:"),  # §2.2 SC example
    (b"A" * 90 + b"\r", b"?"),  # §1.3 the 80-character line limit
    (b"TC\r", b" 5\r\n:"),
]


def test_transcript_has_forty_examples() -> None:
    assert len(TRANSCRIPT) >= 40


def _exchange_socket(sock: socket.socket, data: bytes, expect_len: int) -> bytes:
    sock.sendall(data)
    got = b""
    deadline = time.monotonic() + 2.0
    while len(got) < expect_len and time.monotonic() < deadline:
        ready, _, _ = select.select([sock], [], [], 0.2)
        if ready:
            chunk = sock.recv(4096)
            if not chunk:
                break
            got += chunk
    # anything more within a short grace period would be a framing bug
    ready, _, _ = select.select([sock], [], [], 0.01)
    if ready:
        got += sock.recv(4096)
    return got


def test_transcript_over_tcp(server) -> None:
    with socket.create_connection((server.host, server.port), timeout=2.0) as sock:
        for sent, expected in TRANSCRIPT:
            assert _exchange_socket(sock, sent, len(expected)) == expected, sent
        assert _exchange_socket(sock, b"WH\r", 6) == b"IHA\r\n:"


def _exchange_serial(port: serial.Serial, data: bytes, expect_len: int) -> bytes:
    """Write ``data``; what comes back within 2 s once ``expect_len`` bytes have, and any
    more that follows at once (which would be a framing bug)."""
    port.write(data)
    got = b""
    deadline = time.monotonic() + 2.0
    while len(got) < expect_len and time.monotonic() < deadline:
        got += port.read(4096)
    return got + port.read(4096)


def test_transcript_over_pty(pty_server) -> None:
    port = serial.serial_for_url(pty_server.path, timeout=0.01)
    try:
        def exchange(data: bytes, expect_len: int) -> bytes:
            return _exchange_serial(port, data, expect_len)

        # Serial echoes until EO0 (Ethernet never does).
        assert exchange(b"EO0\r", 5) == b"EO0\r:"
        for sent, expected in TRANSCRIPT:
            assert exchange(sent, len(expected)) == expected, sent
        assert exchange(b"WH\r", 8) == b"RS232\r\n:"
    finally:
        port.close()


@pytest.mark.parametrize("line", [b"TPA\r\n", b"TPA\n\r"])
def test_lf_is_ignored(server, line: bytes) -> None:
    with socket.create_connection((server.host, server.port), timeout=2.0) as sock:
        assert _exchange_socket(sock, line, 5) == b" 0\r\n:"


def test_the_bridge_watchdog_stops_the_axes_when_the_heartbeat_stops() -> None:
    """``hil.stand.watchdog``'s routine, run by the emulator as a controller would: motors on while
    the heartbeat changes, off about one timeout after it stops (controller TIME)."""
    from drivers.clock import LockstepClock
    from emulators.galil import DMC4030, LocalLink
    from hil.stand.watchdog import Watchdog

    ctl = DMC4030()
    clock = LockstepClock()
    clock.attach(ctl)
    link = LocalLink(ctl)
    dog = Watchdog("AB", "C", timeout_ms=100.0)
    assert link.command(dog.protection()) == b"::::::"
    program = dog.program().split("\n")
    assert link.send(b"DL\r" + b"".join(p.encode() + b"\r" for p in program) + b"\\\r") == b"::"
    assert link.command("hb=0;" + dog.start() + ";SH") == b":::"
    for k in range(1, 51):  # half a second of heartbeats at 100 Hz
        clock.advance(0.01)
        link.command(f"hb={k}")
    assert link.command("MG _MOA,_MOB,_MOC") == b" 0.0000 0.0000 0.0000\r\n:"
    clock.advance(0.3)  # the host has gone quiet
    assert link.command("MG _MOA,_MOB,_MOC") == b" 1.0000 1.0000 1.0000\r\n:"
    seen, fired = (float(link.command(f"MG {v}")[:-3]) for v in ("ht", "hf"))
    assert 100.0 <= (fired - seen) * 1000 / 1024 <= 110.0
