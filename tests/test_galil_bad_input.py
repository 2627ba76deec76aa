"""Whatever arrives on the link, the emulator answers as the controller would and keeps going."""

from __future__ import annotations

import socket
import time

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from drivers.galil import Galil, GalilCommandError, GalilConnectionError
from emulators.galil import DMC4030, LocalLink


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.binary(max_size=200))
def test_interpreter_survives_arbitrary_bytes(data: bytes) -> None:
    ctl = DMC4030()
    link = LocalLink(ctl)
    link.send(data)
    link.send(b"\r")
    if link.port.download is not None:  # the bytes happened to start a DL
        link.send(b"\\\r")
    assert ctl.internal_errors == 0
    assert link.command("MG{F1.0} 1+1").endswith(b" 2\r\n:")


@settings(max_examples=200, deadline=None)
@given(st.text(alphabet=st.characters(min_codepoint=32, max_codepoint=126), max_size=60))
def test_interpreter_survives_printable_lines(line: str) -> None:
    ctl = DMC4030()
    link = LocalLink(ctl)
    reply = link.send(line.encode() + b"\r")
    if link.port.download is not None:
        link.send(b"\\\r")
    assert ctl.internal_errors == 0
    assert reply.count(b":") + reply.count(b"?") >= 1 or line.strip().startswith("DL")


def test_non_ascii_and_lone_cr(controller) -> None:
    link = LocalLink(controller)
    assert link.send("TPÄ\r".encode()) == b"?"
    assert link.send(b"\r") == b":"
    assert link.send(b"\xff\xfe\r") == b"?"
    assert link.command("TPA") == b" 0\r\n:"


def test_half_command_then_disconnect(server, galil: Galil) -> None:
    with socket.create_connection((server.host, server.port)) as sock:
        sock.sendall(b"PAA=10")
    time.sleep(0.05)
    assert galil.command("MG _PAA") == "0.0000"


def test_client_that_never_reads_does_not_block_others(server, galil: Galil) -> None:
    hog = socket.create_connection((server.host, server.port))
    hog.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    try:
        hog.setblocking(False)
        sent = 0
        for _ in range(2000):
            try:
                sent += hog.send(b"ID\r" * 100)
            except BlockingIOError:
                break
        assert galil.command("MG _BV") == "3.0000"
    finally:
        hog.close()


def test_ninth_connection_is_refused(server) -> None:
    socks = [socket.create_connection((server.host, server.port)) for _ in range(8)]
    try:
        for s in socks:
            s.sendall(b"WH\r")
            assert s.recv(16).startswith(b"IH")
        ninth = socket.create_connection((server.host, server.port))
        ninth.settimeout(2.0)
        with pytest.raises((ConnectionResetError, ConnectionAbortedError, BrokenPipeError)):
            ninth.sendall(b"WH\r")
            data = ninth.recv(16)
            if data == b"":
                raise ConnectionResetError
        ninth.close()
        socks[0].close()  # a freed handle is available again
        time.sleep(0.2)
        with socket.create_connection((server.host, server.port)) as again:
            again.sendall(b"WH\r")
            assert again.recv(16) == b"IHA\r\n:"
    finally:
        for s in socks:
            s.close()


def test_rejected_command_raises_typed_error(galil: Galil) -> None:
    with pytest.raises(GalilCommandError) as err:
        galil.command("KP 5000")
    assert err.value.code == 6
    assert err.value.message == "Number out of range"
    assert err.value.command == "KP 5000"
    assert galil.command("TC") == "0"  # the driver read (and so cleared) the code


def test_compound_line_error_in_middle(galil: Galil) -> None:
    with pytest.raises(GalilCommandError):
        galil.command("x=1;KP 9999;y=2")
    assert galil.command("MG x,y") == "1.0000 2.0000"


def test_lost_link_raises_and_reconnects(controller) -> None:
    from emulators.galil import GalilServer

    srv = GalilServer(controller)
    g = Galil.open(srv.url, timeout=1.0)
    port = srv.port
    srv.close()
    with pytest.raises(GalilConnectionError):
        g.command("TPA")
    assert not g.connected
    with pytest.raises(GalilConnectionError):
        g.command("TPA")
    srv2 = GalilServer(controller, port=port)
    try:
        g.reconnect()
        assert g.command("TPA") == "0"
    finally:
        g.close()
        g.close()
        srv2.close()


def test_unsolicited_messages_are_separated(galil: Galil, clock) -> None:
    galil.command("CW1;CFI")
    galil.download('#HELLO\nMG "hello from thread"\nMG 6*7\nEN')
    galil.command("XQ #HELLO")
    clock.advance(0.01)
    assert galil.command("MG 1") == "1.0000"  # replies are not polluted
    messages: list[str] = []
    deadline = time.monotonic() + 2.0
    while len(messages) < 2 and time.monotonic() < deadline:
        messages += galil.messages(timeout=0.2)
    assert messages == ["hello from thread", " 42.0000"]


def test_program_error_prints_code(galil: Galil, clock) -> None:
    galil.command("CW1;CFI")
    galil.download("#BAD\nKP 99999\nEN")
    galil.command("XQ #BAD")
    clock.advance(0.01)
    assert galil.messages(timeout=0.5) == ["?6 KP 99999"]
    assert galil.number("MG _NO") == 0


def test_ih_closes_other_handles_but_answers_the_sender(server) -> None:
    other = socket.create_connection((server.host, server.port))
    me = socket.create_connection((server.host, server.port))
    try:
        other.sendall(b"WH\r")
        assert other.recv(16) == b"IHA\r\n:"
        me.sendall(b"IHT=>-3\r")  # EPICS's "close all other connections"
        assert me.recv(16) == b":"
        other.settimeout(2.0)
        assert other.recv(16) == b""  # closed by the controller
        me.sendall(b"IHS=>-2\r")  # close my own handle, after the reply
        me.settimeout(2.0)
        assert me.recv(16) == b":"
        assert me.recv(16) == b""
    finally:
        other.close()
        me.close()


def test_a_free_port_whose_udp_twin_is_taken_is_skipped(controller, monkeypatch) -> None:
    """The controller serves TCP and UDP on one port number. When the kernel's free TCP port
    has its UDP number taken by another process, the server picks again instead of failing
    (two campaign workers met this), and both sockets still share the number."""
    from emulators.galil import GalilServer

    taken = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    taken.bind(("127.0.0.1", 0))
    busy = taken.getsockname()[1]
    real = socket.create_server
    calls = []

    def first_on_the_busy_number(address, **kw):
        calls.append(address)
        return real(("127.0.0.1", busy) if len(calls) == 1 else address, **kw)

    monkeypatch.setattr(socket, "create_server", first_on_the_busy_number)
    try:
        srv = GalilServer(controller)
    except OSError:
        taken.close()
        pytest.skip("the UDP port's TCP twin was itself taken")
    try:
        assert len(calls) == 2 and srv.port != busy
        assert srv._udp is not None and srv._udp.getsockname()[1] == srv.port
        g = Galil.open(srv.url, timeout=1.0)
        assert g.command("TPA") == "0"
        g.close()
    finally:
        srv.close()
        taken.close()
    with pytest.raises(OSError):  # a port asked for by number is not silently changed
        taken = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        taken.bind(("127.0.0.1", 0))
        try:
            GalilServer(controller, port=taken.getsockname()[1])
        finally:
            taken.close()
