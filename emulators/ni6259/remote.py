"""The cards for other processes: the rack's virtual CAN bus behind a python-can-remote server.

A client in another process opens ``can.Bus("ws://HOST:PORT/", interface="remote")`` (the
driver's ``DaqSystem.open("can", bus="remote", url=...)``); the server gives it a bus on the
same in-process virtual channel the cards sit on. It binds 127.0.0.1 unless told otherwise.

python-can-remote's server is also a small web server for its trace page, and it serves any
file a path names (``/../../etc/passwd`` included); it reads a frame of whatever length the
header declares, and takes any number of clients. This server keeps its websocket and nothing
else: every other request gets 404, a frame over :data:`MAX_FRAME` bytes closes that client
(1009, "message too big"), at most :data:`MAX_CLIENTS` are served at once (503 beyond), and
with a ``token`` the websocket is only at ``/TOKEN`` (403 elsewhere), which the client puts in
its URL (``ws://HOST:PORT/TOKEN``).
"""

from __future__ import annotations

import contextlib
import hmac
import logging
import struct
import threading

log = logging.getLogger(__name__)

#: A CAN FD frame in the binary protocol is 79 bytes; a JSON event a few hundred.
MAX_FRAME = 65536
MAX_CLIENTS = 8


def _server_classes():
    """The hardened handler and websocket, built on python-can-remote's own classes."""
    try:
        from can_remote import server as remote
        from can_remote import websocket as ws
    except ImportError as exc:  # pragma: no cover - a dependency of the project
        raise RuntimeError("the remote bus needs python-can-remote "
                           "(pip install python-can-remote)") from exc
    handler = _handler_class(remote, ws, _bounded_websocket(ws))

    class Server(remote.RemoteServer):
        def __init__(self, host: str, port: int, token: str, **config) -> None:
            self.token = token
            self.lock = threading.Lock()
            super().__init__(host, port, **config)
            self.RequestHandlerClass = handler

        def handle_error(self, request, client_address) -> None:
            log.info("CAN client %s: error", client_address, exc_info=True)

    return Server


def _bounded_websocket(ws):
    """python-can-remote's websocket, refusing a frame longer than MAX_FRAME."""

    class BoundedWebSocket(ws.WebSocket):
        """Refuses a frame longer than MAX_FRAME before reading (or allocating) it."""

        def read_frame(self):
            b1, b2 = self._read_exactly(2)
            length = b2 & 0x7F
            if length == 126:
                (length,) = struct.unpack(">H", self._read_exactly(2))
            elif length == 127:
                (length,) = struct.unpack(">Q", self._read_exactly(8))
            if length > MAX_FRAME:
                raise ws.WebsocketClosed(1009, f"frame of {length} bytes > {MAX_FRAME}")
            mask = self._read_exactly(4) if b2 & 0x80 else None
            data = self._read_exactly(length)
            if mask is not None:
                data = bytearray(b ^ mask[i % 4] for i, b in enumerate(data))
            return b1 & 0xF, data

    return BoundedWebSocket


def _handler_class(remote, ws, socket_class):
    """python-can-remote's request handler, serving only the token's websocket.

    To at most MAX_CLIENTS clients at once.
    """

    class Handler(remote.ClientRequestHandler):
        def do_GET(self) -> None:  # noqa: N802 - http.server's name
            if self.headers.get("Upgrade", "").lower() != "websocket":
                self.send_error(404, "only the CAN websocket is served here")
                return
            token = self.server.token
            if token and not hmac.compare_digest(self.path.encode(), f"/{token}".encode()):
                self.send_error(403, "wrong or missing token")
                return
            if "Sec-WebSocket-Key" not in self.headers:
                self.send_error(400, "not a websocket handshake")
                return
            with self.server.lock:
                if len(self.server.clients) >= MAX_CLIENTS:
                    self.send_error(503, f"{MAX_CLIENTS} clients already")
                    return
            self._serve_websocket()

        def do_POST(self) -> None:  # noqa: N802
            self.send_error(404)

        do_PUT = do_DELETE = do_HEAD = do_POST  # noqa: N815

        def _serve_websocket(self) -> None:
            self.send_response(101)
            self.send_header("Upgrade", "WebSocket")
            self.send_header("Connection", "Upgrade")
            self.send_header("Sec-WebSocket-Accept",
                             ws.get_accept_key(self.headers["Sec-WebSocket-Key"]))
            offered = [p.strip() for p in
                       self.headers.get("Sec-WebSocket-Protocol", "can.json.v1").split(",")]
            protocol = ("can.binary+json.v1" if "can.binary+json.v1" in offered
                        else "can.json.v1")
            self.send_header("Sec-WebSocket-Protocol", protocol)
            self.end_headers()
            self.close_connection = True  # the socket is the websocket's, then it is done
            socket = socket_class(None, protocol, sock=self.request)
            try:
                client = remote.RemoteServerProtocol(self.server.config, socket)
            except Exception as exc:  # a client that never asked for a bus properly
                log.info("refused a CAN client: %s", exc)
                code = exc.code if isinstance(exc, ws.WebsocketClosed) else 1002
                with contextlib.suppress(OSError):
                    socket.close(code, str(exc)[:100])
                return
            with self.server.lock:
                self.server.clients.append(client)
            try:
                client.run()
            finally:
                with self.server.lock:
                    self.server.clients.remove(client)

        def handle(self) -> None:
            try:
                super().handle()
            except (OSError, ws.WebsocketClosed) as exc:  # a client that went away
                log.info("CAN client ended: %s", exc)

    return Handler


class RemoteBusServer:
    """The rack's bus on ``ws://host:port/[token]`` for clients in other processes."""

    def __init__(self, channel: str, host: str = "127.0.0.1", port: int = 0,
                 token: str = "") -> None:
        server = _server_classes()
        self.token = token
        self._server = server(host, port, token, interface="virtual", channel=channel,
                              ignore_config=True)
        self.host, self.port = self._server.server_address[:2]
        self._thread = threading.Thread(target=self._server.serve_forever, name="can-remote",
                                        daemon=True)
        self._thread.start()

    @property
    def url(self) -> str:
        """The websocket URL other processes reach the bus at."""
        return f"ws://{self.host}:{self.port}/{self.token}"

    def close(self) -> None:
        """Stop serving the bus."""
        self._server.shutdown()
        self._server.server_close()
        self._thread.join(timeout=2.0)
