"""What the emulators serve lets no one in: no files from the CAN server, bounded frames and
clients, a token; Galil handles that a forgetful or hostile client cannot hold for good; a
program download bounded by the controller's program memory."""

from __future__ import annotations

import base64
import os
import socket
import struct
import time

import can
import pytest

from drivers.galil import Galil
from emulators.galil import DMC4030, GalilServer
from emulators.ni6259.remote import MAX_CLIENTS, RemoteBusServer


@pytest.fixture
def bus_server():
    server = RemoteBusServer(f"hil-test-{os.getpid()}-{time.monotonic_ns()}", "127.0.0.1", 0)
    yield server
    server.close()


def http(server: RemoteBusServer, request: bytes) -> bytes:
    """One raw HTTP exchange (as ``curl --path-as-is`` sends it)."""
    with socket.create_connection((server.host, server.port), timeout=5) as s:
        s.sendall(request)
        out = b""
        while True:
            chunk = s.recv(65536)
            if not chunk:
                break
            out += chunk
            if b"\r\n\r\n" in out and len(out) > 2000:
                break
        return out


def handshake(path: str = "/") -> bytes:
    key = base64.b64encode(os.urandom(16)).decode()
    return (f"GET {path} HTTP/1.1\r\nHost: 127.0.0.1\r\nUpgrade: websocket\r\n"
            f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n"
            "Sec-WebSocket-Protocol: can.binary+json.v1\r\n\r\n").encode()


@pytest.mark.parametrize("path", ["/../../../../etc/passwd", "/proc/self/environ", "/",
                                  "/index.html"])
def test_the_can_server_serves_no_files(bus_server, path) -> None:
    reply = http(bus_server, f"GET {path} HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n"
                 .encode())
    assert reply.startswith(b"HTTP/1.1 404")
    assert b"root:" not in reply and b"PATH=" not in reply


def test_an_oversize_frame_closes_only_its_client(bus_server) -> None:
    with socket.create_connection((bus_server.host, bus_server.port), timeout=5) as s:
        s.sendall(handshake())
        assert s.recv(4096).startswith(b"HTTP/1.1 101")
        # a binary frame declaring 1 GiB (masked, as clients send): refused from its header
        s.sendall(bytes([0x82, 0x80 | 127]) + struct.pack(">Q", 1 << 30) + os.urandom(4))
        s.settimeout(5)
        rest = b""
        while chunk := s.recv(4096):
            rest += chunk
    assert len(rest) < 4096  # closed without a reply to speak of, and nothing grew
    with can.Bus(bus_server.url, interface="remote") as bus:  # the server still serves
        assert bus.channel_info


def test_clients_are_bounded(bus_server) -> None:
    buses = [can.Bus(bus_server.url, interface="remote") for _ in range(MAX_CLIENTS)]
    try:
        reply = http(bus_server, handshake())
        assert reply.startswith(b"HTTP/1.1 503")
    finally:
        for b in buses:
            b.shutdown()


def test_a_token_guards_the_bus() -> None:
    server = RemoteBusServer(f"hil-token-{os.getpid()}", "127.0.0.1", 0, token="s3cret")
    try:
        assert http(server, handshake("/")).startswith(b"HTTP/1.1 403")
        assert http(server, handshake("/wrong")).startswith(b"HTTP/1.1 403")
        assert server.url.endswith("/s3cret")
        with can.Bus(server.url, interface="remote") as bus:
            assert bus.channel_info
    finally:
        server.close()


@pytest.fixture
def galil_server():
    server = GalilServer(DMC4030(), host="127.0.0.1", port=0, idle_timeout=0.5)
    yield server
    server.close()


def answers(server: GalilServer) -> bool:
    try:
        with Galil.open(server.url, timeout=1.0) as g:
            return g.number("MG 7") == 7.0
    except Exception:
        return False


def test_eight_idle_tcp_connections_do_not_lock_everyone_out(galil_server) -> None:
    idle = [socket.create_connection((galil_server.host, galil_server.port)) for _ in range(8)]
    try:
        time.sleep(0.1)
        assert not answers(galil_server)  # a ninth master gets the controller's reset
        time.sleep(0.6)  # past the idle timeout
        assert answers(galil_server)  # the longest-silent handle was released for it
    finally:
        for s in idle:
            s.close()


def test_udp_handles_are_released_when_idle(galil_server) -> None:
    socks = []
    for _ in range(8):  # eight source ports, each a handle
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.sendto(b"MG 1\r", (galil_server.host, galil_server.port))
        socks.append(s)
    time.sleep(0.1)
    assert len(galil_server.controller.handles) == 8
    time.sleep(0.6)
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.settimeout(2.0)
    probe.sendto(b"MG 2\r", (galil_server.host, galil_server.port))
    assert probe.recv(100).startswith(b" 2.0000")
    assert len(galil_server.controller.handles) == 1  # only the probe holds one now
    for s in [*socks, probe]:
        s.close()


def test_an_unterminated_download_is_bounded(galil_server) -> None:
    ctl = galil_server.controller
    with socket.create_connection((galil_server.host, galil_server.port), timeout=5) as s:
        s.sendall(b"DL\r")
        chunk = b"x" * 65536
        for _ in range(64):  # 4 MB of one line that never ends
            s.sendall(chunk)
        s.sendall(b"\r" + b"MG 1\r" * 3000)  # and more lines than the program memory
        time.sleep(0.2)
        port = next(iter(ctl.handles.values()))
        assert len(port.buffer) <= 80 and len(port.download) <= 2000
        s.sendall(b"\\\r")
        s.settimeout(5)
        reply = b""
        while not reply.endswith(b"??"):
            reply += s.recv(100)
        s.sendall(b"TC1\r")
        tc = b""
        while not tc.endswith(b":"):
            tc += s.recv(100)
    assert tc.startswith(b"60 ")
    assert ctl.program == []  # nothing of it was kept
