"""The DMC-4030 emulator on real links: TCP handles, UDP handles, a pty, and in-process.

* TCP (port 23 semantics): each connection takes one of the eight Ethernet handles A–H; a
  ninth gets a TCP reset, as the controller sends one (DMC-40x0 user manual, Ethernet page).
* UDP: each new peer that sends a command takes a handle; replies go back as datagrams, and
  ``DR`` streams data records to a UDP handle.
* Idle handles: a real controller keeps a handle until ``IH…=>`` closes it or the TCP
  connection ends, so eight forgotten clients (a UDP socket per run, say) would lock everyone
  out until a reset. The emulator's rule: a UDP handle whose peer has sent nothing for
  ``idle_timeout`` seconds and that is not the data-record target is released; and when every
  handle is taken, a newcomer gets the one whose peer has been silent longest, if that is
  longer than ``idle_timeout`` (a data-record target or a TCP connection included) — otherwise
  it gets what a real controller gives a ninth master, a TCP reset (or silence, over UDP).
  Accepted TCP connections use keep-alive, so a peer that vanished is noticed by the kernel.
* A pty in raw mode is a virtual RS-232 port (echo on until ``EO0``).
* :class:`LocalLink` talks to the controller in-process, bytes in and bytes out.

Everything binds 127.0.0.1 unless told otherwise. Nothing a client sends can stop the
server: bad bytes get ``?`` from the interpreter, a dead client only ends its own handle.
"""

from __future__ import annotations

import contextlib
import errno
import logging
import os
import select
import socket
import struct
import threading
import time
import tty

from drivers.galil import turnaround
from drivers.galil.turnaround import Turnaround

from .controller import Controller
from .model import Port

log = logging.getLogger(__name__)

#: Unsolicited bytes kept for a client that is not reading, before the oldest are dropped.
MAX_PENDING = 65536
BIND_ATTEMPTS = 20  # picks of a free port before giving up (see GalilServer._bind)
#: Seconds of silence after which a handle may be released (see the module docstring).
IDLE_TIMEOUT = 60.0


class _TcpHandle:
    """One accepted connection: replies from its own thread, pushes from the servo thread.

    Pushed bytes (unsolicited messages) wait in ``pending`` under a lock never held across
    I/O, so the servo loop never blocks on a client; whoever releases the send lock last
    flushes them, which closes the race between a reply in flight and a push.
    """

    def __init__(self, sock: socket.socket) -> None:
        self.sock = sock
        self.lock = threading.Lock()  # serialises writes to the socket
        self._pending_lock = threading.Lock()
        self.pending = bytearray()
        self.dropped = 0
        self.close_after_reply = False

    def _take(self) -> bytes:
        with self._pending_lock:
            data = bytes(self.pending)
            self.pending.clear()
        return data

    def send_reply(self, data: bytes) -> None:
        with self.lock:
            self.sock.sendall(self._take() + data)
        self._flush()

    def push(self, data: bytes) -> None:
        with self._pending_lock:
            self.pending += data
            excess = len(self.pending) - MAX_PENDING
            if excess > 0:
                del self.pending[:excess]
                self.dropped += excess
        self._flush()

    def _flush(self) -> None:
        while self.pending:
            if not self.lock.acquire(blocking=False):
                return  # the holder flushes after it releases
            try:
                data = self._take()
                try:
                    sent = self.sock.send(data, socket.MSG_DONTWAIT)
                except (BlockingIOError, InterruptedError):
                    sent = 0
                except OSError:
                    return
                if sent < len(data):
                    with self._pending_lock:
                        self.pending[:0] = data[sent:]
                    return  # the client is not reading: keep it for later
            finally:
                self.lock.release()


def _keep_alive(sock: socket.socket) -> None:
    """TCP keep-alive probes after 10 s of silence.

    A peer that vanished (a killed host, a pulled cable) frees its handle within about 40 s instead
    of never.
    """
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_KEEPALIVE, 1)
    for name, value in (("TCP_KEEPIDLE", 10), ("TCP_KEEPINTVL", 10), ("TCP_KEEPCNT", 3)):
        option = getattr(socket, name, None)
        if option is not None:
            sock.setsockopt(socket.IPPROTO_TCP, option, value)


class GalilServer:
    """Serve a :class:`Controller` on TCP + UDP at ``host:port`` (0 picks a free port).

    ``poll``: after a reply, poll for a quick client's next command by
    :mod:`drivers.galil.turnaround`'s rule (``hil emulate galil``, where clients of every kind
    talk to the controller). A stand's controller does not: its process runs the stand's
    physics and cards in real time beside it, and the bridge talks to it once a cycle.
    """

    def __init__(self, controller: Controller, host: str = "127.0.0.1", port: int = 0,
                 udp: bool = True, idle_timeout: float = IDLE_TIMEOUT,
                 poll: bool = False) -> None:
        self.controller = controller
        self.idle_timeout = idle_timeout
        self._window = turnaround.WINDOW if poll else 0.0
        self._tcp, self._udp = self._bind(host, port, udp)
        self.host, self.port = self._tcp.getsockname()[:2]
        if udp:
            self._udp_ports: dict[tuple[str, int], Port] = {}
        self._connections: dict[Port, _TcpHandle] = {}
        self._threads: list[threading.Thread] = []
        self._closing = threading.Event()
        controller.on_close_handle = self._close_handle
        self._spawn(self._accept_loop, "galil-tcp-accept")
        if self._udp is not None:
            self._spawn(self._udp_loop, "galil-udp")

    @staticmethod
    def _bind(host: str, port: int, udp: bool
              ) -> tuple[socket.socket, socket.socket | None]:
        """The TCP listener and the UDP socket on one port number, as the controller has them.

        With ``port=0`` the kernel picks a free TCP port, and the same number may be taken for
        UDP by another process (a second stand's data-record client, say): then pick again,
        a bounded number of times. Two campaign workers met this once in 200 scenarios.
        """
        for _ in range(BIND_ATTEMPTS if port == 0 else 1):
            tcp = socket.create_server((host, port), reuse_port=False)
            if not udp:
                return tcp, None
            dgram = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            try:
                dgram.bind((host, tcp.getsockname()[1]))
                return tcp, dgram
            except OSError as exc:
                tcp.close()
                dgram.close()
                if exc.errno != errno.EADDRINUSE or port != 0:
                    raise
        raise OSError(errno.EADDRINUSE, f"no port on {host} free for both TCP and UDP "
                                        f"after {BIND_ATTEMPTS} tries")

    @property
    def url(self) -> str:
        """The controller's URL for the driver (``socket://host:port``)."""
        return f"socket://{self.host}:{self.port}"

    def _spawn(self, target, name: str, *args) -> None:
        t = threading.Thread(target=target, args=args, name=name, daemon=True)
        t.start()
        self._threads.append(t)

    # -- TCP -----------------------------------------------------------------------------

    def _accept_loop(self) -> None:
        self._tcp.settimeout(0.1)  # wake up to notice close()
        while not self._closing.is_set():
            try:
                sock, peer = self._tcp.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            sock.settimeout(None)
            _keep_alive(sock)
            handle = _TcpHandle(sock)
            port = Port("tcp", push=handle.push, peer=peer[:2], local_port=self.port)
            if not self._open_handle(port):
                # All eight handles busy: the controller answers a ninth master with a reset.
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
                sock.close()
                continue
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            self._connections[port] = handle
            self._spawn(self._serve_tcp, f"galil-handle-{port.letter}", port, handle)

    def _serve_tcp(self, port: Port, handle: _TcpHandle) -> None:
        sock = handle.sock
        turn, fd = Turnaround(self._window, peer=port.peer), sock.fileno()
        try:
            while not self._closing.is_set() and not port.closed:
                turn.before_read(fd)
                data = sock.recv(4096)
                turn.after_read()
                if not data:
                    break
                port.last_heard = time.monotonic()
                reply = self.controller.receive(data, port)
                if reply:
                    handle.send_reply(reply)
                    turn.spoke()
                if handle.close_after_reply:
                    break
        except OSError:
            pass  # reset by the client: its handle is freed below
        finally:
            self.controller.close_handle(port)
            self._connections.pop(port, None)
            with contextlib.suppress(OSError):
                sock.close()

    def _close_handle(self, port: Port, sender: bool) -> None:
        """IH…=> closes a handle (called under the controller lock); the sender after its reply."""
        if port.kind == "udp":
            self.controller.close_handle(port)
            self._udp_ports.pop(port.peer, None)
            return
        handle = self._connections.get(port)
        if handle is None:
            return
        handle.close_after_reply = True
        if not sender:
            with contextlib.suppress(OSError):
                handle.sock.shutdown(socket.SHUT_RDWR)

    # -- UDP -----------------------------------------------------------------------------

    def _udp_loop(self) -> None:
        assert self._udp is not None
        sock = self._udp
        try:
            sock.settimeout(0.1)
            turn, fd = Turnaround(self._window), sock.fileno()
        except OSError:  # closed before this thread began: nothing to serve
            return
        while not self._closing.is_set():
            try:
                turn.before_read(fd)
                data, peer = sock.recvfrom(2048)
            except TimeoutError:
                continue
            except (OSError, ValueError):  # closed (a closed socket's fileno is -1)
                return
            finally:
                turn.after_read()
            self._release_idle_udp()
            port = self._udp_ports.get(peer)
            if port is None:
                port = Port("udp", peer=peer[:2], local_port=self.port,
                            push=lambda d, p=peer: self._udp_send(d, p))
                if not self._open_handle(port):
                    continue  # no handle free: the datagram is ignored
                self._udp_ports[peer] = port
            port.last_heard = time.monotonic()
            reply = self.controller.receive(data, port)
            if reply:
                self._udp_send(reply, peer)
                turn.spoke()

    # -- handle management (see the module docstring) ----------------------------------

    def _open_handle(self, port: Port) -> bool:
        """A free handle, or the longest-silent one past the idle timeout, or False."""
        if self.controller.open_handle(port):
            return True
        now = time.monotonic()
        with self.controller.lock:
            held = [p for p in self.controller.handles.values() if p.kind in ("tcp", "udp")]
        stale = [p for p in held if now - p.last_heard > self.idle_timeout]
        if not stale:
            return False
        self._release(min(stale, key=lambda p: p.last_heard))
        return self.controller.open_handle(port)

    def _release_idle_udp(self) -> None:
        """UDP handles that hold nothing (not the DR target) and whose peer went quiet."""
        now = time.monotonic()
        ctl = self.controller
        for port in list(self._udp_ports.values()):
            if ctl.dr_handle != port.handle and now - port.last_heard > self.idle_timeout:
                self._release(port)

    def _release(self, port: Port) -> None:
        log.info("releasing idle handle %s (%s %s)", port.letter, port.kind, port.peer)
        if port.kind == "udp":
            self.controller.close_handle(port)
            self._udp_ports.pop(port.peer, None)
            return
        handle = self._connections.get(port)
        self.controller.close_handle(port)
        if handle is not None:
            with contextlib.suppress(OSError):
                handle.sock.shutdown(socket.SHUT_RDWR)

    def _udp_send(self, data: bytes, peer: tuple[str, int]) -> None:
        try:
            assert self._udp is not None
            self._udp.sendto(data, peer)
        except OSError:
            pass  # UDP is unreliable by contract; the host counts lost records

    # -- lifecycle ----------------------------------------------------------------------------

    def close(self) -> None:
        """Stop serving and close every socket."""
        self._closing.set()
        # shut down before closing: on Linux that wakes a thread blocked in accept() or
        # recvfrom() at once, where a close alone leaves it to its 0.1 s timeout
        for sock in (self._tcp, self._udp):
            if sock is None:
                continue
            with contextlib.suppress(OSError):
                sock.shutdown(socket.SHUT_RDWR)
            with contextlib.suppress(OSError):
                sock.close()
        for handle in list(self._connections.values()):
            with contextlib.suppress(OSError):
                handle.sock.shutdown(socket.SHUT_RDWR)
        for t in self._threads:
            t.join(timeout=2.0)

    def __enter__(self) -> GalilServer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class PtyServer:
    """The controller's RS-232 main port as a pty in raw mode; clients open :attr:`path`.

    ``poll`` as for :class:`GalilServer`.
    """

    def __init__(self, controller: Controller, poll: bool = False) -> None:
        self.controller = controller
        self._window = turnaround.WINDOW if poll else 0.0
        self.master, self._slave = os.openpty()
        tty.setraw(self._slave)  # no line discipline: bytes pass as on a real wire
        # Keeping our own slave fd open means a client closing its end gives no EIO.
        self.path = os.ttyname(self._slave)
        self.port = Port("serial", push=self._write)
        controller.attach_serial(self.port)
        self._closing = threading.Event()
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._loop, name="galil-pty", daemon=True)
        self._thread.start()

    def _write(self, data: bytes) -> None:
        with self._lock:
            view = memoryview(data)
            while view and not self._closing.is_set():
                try:
                    n = os.write(self.master, view)
                    view = view[n:]
                except BlockingIOError:
                    select.select([], [self.master], [], 0.1)
                except OSError:
                    return

    def _loop(self) -> None:
        turn = Turnaround(self._window)
        while not self._closing.is_set():
            try:
                turn.before_read(self.master)
                ready, _, _ = select.select([self.master], [], [], 0.1)
                turn.after_read()
                if not ready:
                    continue
                data = os.read(self.master, 4096)
            except OSError:
                return
            if data:
                reply = self.controller.receive(data, self.port)
                if reply:
                    self._write(reply)
                    turn.spoke()

    def close(self) -> None:
        """Stop serving the pty."""
        self._closing.set()
        self._thread.join(timeout=2.0)
        with self.controller.lock:
            if self.port in self.controller.serial_ports:
                self.controller.serial_ports.remove(self.port)
        for fd in (self.master, self._slave):
            with contextlib.suppress(OSError):
                os.close(fd)

    def __enter__(self) -> PtyServer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class LocalLink:
    """In-process access: the same interpreter and framing, no socket."""

    def __init__(self, controller: Controller) -> None:
        self.controller = controller
        self.unsolicited = bytearray()
        self.port = Port("local", push=self.unsolicited.extend)

    def send(self, data: bytes) -> bytes:
        """Bytes to the controller; returns its reply bytes."""
        return self.controller.receive(data, self.port)

    def command(self, line: str) -> bytes:
        """A command line to the controller; returns its reply bytes."""
        return self.send(line.encode("ascii") + b"\r")
