"""The view's own process: a Bokeh server on HOST:PORT, fed by the bridge or a recording.

Live (``python -m hil.view.server live HOST:PORT``): pickled messages from the bridge arrive
on stdin and go into the :class:`~hil.view.app.Store`; the first line on stdout is the URL,
and the stop button writes ``stop`` on stdout, which the bridge turns into its safe stop.
When stdin closes (the run ended, or the bridge died) the page says so and the server ends.
Recording (``… recording FILE HOST:PORT``): the store is filled once from the file and the
page has a time slider. A process of its own, so that the server's work never holds the
bridge's interpreter lock; a slow or vanished browser slows only this process.
"""

from __future__ import annotations

import contextlib
import json
import pickle
import socket
import sys
import threading

from hil.view.app import Store, make_document
from hil.view.model import ViewConfig, ViewModel

#: seconds the server stays up after the run ended, for the page to show how it ended
LINGER = 2.0
BIND_ATTEMPTS = 20


def _origins(host: str, port: int) -> list[str]:
    if host in ("127.0.0.1", "localhost"):
        return [f"127.0.0.1:{port}", f"localhost:{port}"]
    return ["*"]  # the lab network: whatever name the browser reached this machine by


def serve(store: Store, host: str, port: int, stop) -> tuple[object, str]:
    """Start the Bokeh server (not its loop); returns it and the page's URL.

    Port 0 picks a free port first (the allowed websocket origins name the port, so it is known
    before).
    """
    from bokeh.server.server import Server

    for attempt in range(BIND_ATTEMPTS):
        chosen = port or _free_port(host)
        try:
            server = Server({"/": make_document(store, stop)}, port=chosen, address=host,
                            allow_websocket_origin=_origins(host, chosen),
                            check_unused_sessions_milliseconds=2000,
                            unused_session_lifetime_milliseconds=5000)
            break
        except OSError:  # taken between the pick and the bind: pick again
            if port or attempt == BIND_ATTEMPTS - 1:
                raise
    server.start()
    shown = "127.0.0.1" if host in ("0.0.0.0", "") else host
    return server, f"http://{shown}:{chosen}/"


def _free_port(host: str) -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.bind((host or "0.0.0.0", 0))
        return probe.getsockname()[1]


def _split(address: str) -> tuple[str, int]:
    host, _, port = address.rpartition(":")
    return host or "127.0.0.1", int(port or 0)


def _live(address: str) -> int:
    store = Store()
    out_lock = threading.Lock()

    def stop() -> None:
        with out_lock:
            sys.stdout.write("stop\n")
            sys.stdout.flush()

    server, url = serve(store, *_split(address), stop)
    with out_lock:
        sys.stdout.write(f"view {url}\n")
        sys.stdout.flush()
    loop = server.io_loop

    def feed() -> None:
        source = sys.stdin.buffer
        try:
            while True:
                message = pickle.load(source)
                with store.lock:
                    kind = message[0]
                    if kind == "config":
                        store.config = message[1]
                    elif kind == "update":
                        _, rows, events, predictions, state = message
                        store.rows.extend(rows)
                        store.events.extend(events)
                        store.predictions.extend(predictions)
                        store.state = state
        except (EOFError, pickle.UnpicklingError, OSError):
            pass  # the bridge is gone: say so on the page, then end
        with store.lock:
            store.ended = True
        loop.add_callback(lambda: loop.call_later(LINGER, loop.stop))

    threading.Thread(target=feed, name="view-feed", daemon=True).start()
    loop.start()
    return 0


def load_recording(path: str) -> Store:
    """A recording's blocks and events through the view's model, in time order."""
    from hil.records.offline import recorded_stand
    from hil.records.recording import read_blocks, read_events, read_properties
    from hil.scenario.config import SafetyLimits

    props = read_properties(path)
    stand = recorded_stand(props, path)
    limits = props.get("safety")
    limits = json.loads(limits) if isinstance(limits, str) else (limits or {})
    safety = SafetyLimits(**{k: v for k, v in limits.items()
                             if k in SafetyLimits.__dataclass_fields__})
    config = ViewConfig.of(stand, str(props.get("actuator", "faulty")), safety,
                           title=f"{props.get('scenario', '')} — {path}")
    model = ViewModel(config)
    blocks = sorted((b for bl in read_blocks(path).values() for b in bl),
                    key=lambda b: b.t_last)
    events = sorted(read_events(path))
    k = 0
    for block in blocks:
        while k < len(events) and events[k][0] <= block.t_last:
            model.event(*events[k])
            k += 1
        model.add(block)
    for e in events[k:]:
        model.event(*e)
    store = Store()
    store.config = config.as_dict()
    store.rows, store.events, store.predictions = model.rows, model.events, model.predictions
    store.state = model.state()
    store.ended = True
    return store


def _recording(path: str, address: str) -> int:
    store = load_recording(path)
    server, url = serve(store, *_split(address), None)
    print(f"view {url}", flush=True)
    with contextlib.suppress(KeyboardInterrupt):  # Ctrl-C ends a recording's view
        server.io_loop.start()
    return 0


def main(argv: list[str]) -> int:
    """The live view's process: ``live`` or ``recording``."""
    if argv and argv[0] == "live":
        return _live(argv[1])
    if argv and argv[0] == "recording":
        return _recording(argv[1], argv[2])
    print("usage: python -m hil.view.server live HOST:PORT | recording FILE HOST:PORT",
          file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
