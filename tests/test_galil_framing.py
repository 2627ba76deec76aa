"""Instruction framing and the commands real clients send, byte for byte over TCP, UDP and
the pty.

The framing cases are the ones public clients depend on: a beamline control system that ends
every command with ``;`` and no CR (so ``TPA;`` must be answered at once), clients that send
``cmd;\\r`` and drain the second ``:``, CR LF line ends, and ``;`` inside strings and
comments. The manuals: "a semicolon or carriage return terminates the instruction".
"""

from __future__ import annotations

import socket

import pytest
import serial
from test_galil_transcript import _exchange_serial, _exchange_socket

from drivers.galil.protocol import count_replies, split_commands

# (bytes sent, exact bytes back), in order from power-up.
FRAMING: list[tuple[bytes, bytes]] = [
    (b"TPA;", b" 0\r\n:"),  # ; alone ends and runs the instruction
    (b"\x12\x16;", b"DMC4030 Rev 1.2h\r\n:"),  # ^R^V ended by ;
    (b"PAA=?;", b" 0\r\n:"),
    (b"MG 1\r", b" 1.0000\r\n:"),  # nothing was left over from the ;-ended commands
    (b"\r", b":"),  # an empty instruction
    (b"TPA;\r", b" 0\r\n::"),  # cmd; CR: the data, then the empty instruction's colon
    (b";;\r", b":::"),  # one terminator per instruction, empty ones too
    (b"TPA\r\n", b" 0\r\n:"),  # LF is ignored
    (b"TPA\n", b""),  # ... so LF alone ends nothing
    (b"\r", b" 0\r\n:"),
    (b'MG "a;b";', b"a;b\r\n:"),  # ; inside a string is text
    (b"'a comment; not a command\r", b":"),  # ' runs to the end of the line
    (b"PR 5;'note;more\r", b"::"),
    (b"NO anything\r", b":"),
    (b"KPA=7;KPA=?\r", b": 7.00\r\n:"),
    (b"TP", b""),  # half an instruction waits for its end ...
    (b"A;", b" 0\r\n:"),  # ... across two packets
]

# The commands and operands real clients send; (bytes sent, exact bytes back).
COMMANDS: list[tuple[bytes, bytes]] = [
    (b"AUA=9\r", b"?"),  # AU is a command (9 is not one of its settings), never a variable
    (b"TC\r", b" 6\r\n:"),
    (b"AUA=1\r", b":"),
    (b"AUA=?\r", b" 1\r\n:"),
    (b"MG _AUA\r", b" 1.0000\r\n:"),
    (b"XY=3\r", b"?"),  # two capitals are a mnemonic; an unknown one is TC 1
    (b"TC\r", b" 1\r\n:"),
    (b"abc=3;abc=?\r", b": 3.0000\r\n:"),  # a variable name does not start with two capitals
    (b"BZC=3\r", b"?"),  # BZ before BA: the axis is not a brushless axis
    (b"TC1\r", b"161 Sine amp axis not initialized\r\n:"),
    (b"BAC\r", b":"),
    (b"BMC=2000\r", b":"),
    (b"BM ,,?\r", b" 2000.0000\r\n:"),
    (b"BZC=3\r", b":"),
    (b"MG _BZC\r", b" 3.0000\r\n:"),
    (b"BR ?\r", b" 0\r\n:"),
    (b"CE ?\r", b" 0\r\n:"),
    (b"MG _HX0\r", b" 0.0000\r\n:"),  # thread 0 not running
    (b"MG _AB\r", b" 1.0000\r\n:"),  # abort input inactive
    (b"CN 1\r", b":"),
    (b"MG _CN\r", b" 1.0000\r\n:"),
    (b"CN -1\r", b":"),
    (b"GAB=?\r", b"-1\r\n:"),  # no gearing master
    (b"GR ?,?\r", b" 0.0000, 0.0000\r\n:"),
    (b"IA ?\r", b"127, 0, 0, 1\r\n:"),
    (b"VS ?\r", b" 25000\r\n:"),
    (b"VA ?\r", b" 256000\r\n:"),
    (b"VD ?\r", b" 256000\r\n:"),
    (b"TI\r", b" 255\r\n:"),
    (b"MG nodim[3]\r", b"?"),  # an array never dimensioned
    (b"TC\r", b" 57\r\n:"),
    (b"ZAA=5\r", b":"),  # ZA is the record's user variable, a command
    (b"MG _ZAA\r", b" 5.0000\r\n:"),
    (b"OB 2,1\r", b":"),
    (b"MG @OUT[2]\r", b" 1.0000\r\n:"),
    (b"JP #A\r", b"?"),  # control flow only runs in a program
    (b"TC\r", b" 2\r\n:"),
    (b"CM AB\r", b"?"),  # a DMC-40x0 command the emulator refuses: contour mode
    (b"TC\r", b" 1\r\n:"),
]


@pytest.mark.parametrize("cases", [FRAMING, COMMANDS], ids=["framing", "commands"])
def test_over_tcp(server, cases) -> None:
    with socket.create_connection((server.host, server.port), timeout=2.0) as sock:
        for sent, expected in cases:
            assert _exchange_socket(sock, sent, len(expected)) == expected, sent


@pytest.mark.parametrize("cases", [FRAMING, COMMANDS], ids=["framing", "commands"])
def test_over_udp(server, cases) -> None:
    """Each case one datagram; the replies come back to the sender's port."""
    udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    udp.settimeout(2.0)
    try:
        udp.connect((server.host, server.port))
        for sent, expected in cases:
            assert _exchange_socket(udp, sent, len(expected)) == expected, sent
    finally:
        udp.sendall(b"IHS=>-1\r")
        udp.close()


@pytest.mark.parametrize("cases", [FRAMING, COMMANDS], ids=["framing", "commands"])
def test_over_pty(pty_server, cases) -> None:
    port = serial.serial_for_url(pty_server.path, timeout=0.01)
    try:
        assert _exchange_serial(port, b"EO0\r", 5) == b"EO0\r:"  # echo until EO0
        for sent, expected in cases:
            assert _exchange_serial(port, sent, len(expected)) == expected, sent
    finally:
        port.close()


@pytest.mark.parametrize(("line", "parts"), [
    ("TPA", ["TPA"]),
    ("TPA;", ["TPA", ""]),
    ("a;;b", ["a", "", "b"]),
    ('MG "x;y";TP', ['MG "x;y"', "TP"]),
    ("PR 5;'c;d", ["PR 5", "'c;d"]),
    ("'all;comment", ["'all;comment"]),
])
def test_the_driver_counts_what_the_controller_answers(line: str, parts: list[str]) -> None:
    assert split_commands(line) == parts
    assert count_replies(line) == len(parts)


def test_the_driver_reads_every_reply_of_a_trailing_semicolon(galil) -> None:
    assert galil.command("TPA;") == "0"
    assert galil.command("MG 7") == "7.0000"  # nothing left in the pipe
