"""The cards for other processes: the rack's virtual CAN bus behind a python-can-remote server.

A client in another process opens ``can.Bus("ws://HOST:PORT/", interface="remote")`` (the
driver's ``DaqSystem.open("can", bus="remote", url=...)``); the server gives it a bus on the
same in-process virtual channel the cards sit on. It binds 127.0.0.1 unless told otherwise.
"""

from __future__ import annotations

import threading


class RemoteBusServer:
    def __init__(self, channel: str, host: str = "127.0.0.1", port: int = 0) -> None:
        try:
            from can_remote.server import RemoteServer
        except ImportError as exc:  # pragma: no cover - the extra is part of [test]
            raise RuntimeError("the remote bus needs python-can-remote "
                               "(pip install python-can-remote)") from exc
        self._server = RemoteServer(host, port, interface="virtual", channel=channel,
                                    ignore_config=True)
        self.host, self.port = self._server.server_address[:2]
        self._thread = threading.Thread(target=self._server.serve_forever, name="can-remote",
                                        daemon=True)
        self._thread.start()

    @property
    def url(self) -> str:
        return f"ws://{self.host}:{self.port}/"

    def close(self) -> None:
        self._server.shutdown()
        self._server.server_close()
        self._thread.join(timeout=2.0)
