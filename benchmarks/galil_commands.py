"""Galil link throughput, as ratios against a bare TCP echo measured in the same run.

* ``MG _TPA`` round trips through the driver against the emulator (its own process,
  real-time servo running), next to a bare TCP echo server (its own process) that answers
  each line with the same reply bytes, driven by a bare socket client; the two are measured
  in interleaved batches and reported as medians;
* the same against a polling echo: the bare echo with the emulator's turnaround rule
  (:mod:`drivers.galil.turnaround`), so that it polls for its client's next line after each
  reply, as ``hil emulate galil`` does, and its bare client blocks, as the driver does. The
  bare echo sleeps and pays a wake-up on every line; the polling echo is the like-for-like
  floor, and its ratio is the interpreter's and the driver's own cost;
* QR records/s sustained through the driver;
* DR at n=2 for 10 s over UDP, with the count of lost records.

Prints a human table and, last, one JSON line.
"""

from __future__ import annotations

import json
import socket
import statistics
import subprocess
import sys
import time

from drivers.galil.turnaround import WINDOW

ECHO = r"""
import socket, sys
from drivers.galil.turnaround import Turnaround
window = float(sys.argv[1])
turn = Turnaround(window) if window else None  # the bare echo: not even the rule's calls
srv = socket.create_server(("127.0.0.1", 0)); print(srv.getsockname()[1], flush=True)
c, _ = srv.accept(); c.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
while True:
    if turn:
        turn.before_read(c.fileno())
    d = c.recv(4096)
    if turn:
        turn.after_read()
    if not d:
        break
    c.sendall(b" 0.0000\r\n:" * d.count(b"\r"))
    if turn:
        turn.spoke()
"""


def _spawn(code: list[str]) -> tuple[subprocess.Popen, str]:
    proc = subprocess.Popen(code, stdout=subprocess.PIPE, text=True)
    return proc, proc.stdout.readline()


def _echo_batch(sock: socket.socket, n: int) -> float:
    t = time.perf_counter()
    for _ in range(n):
        sock.sendall(b"MG _TPA\r")
        got = b""
        while not got.endswith(b":"):
            got += sock.recv(64)
    return n / (time.perf_counter() - t)


def _connect(port: str) -> socket.socket:
    sock = socket.create_connection(("127.0.0.1", int(port)))
    sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    return sock


def _driver_batch(galil, n: int) -> float:
    t = time.perf_counter()
    for _ in range(n):
        galil.command("MG _TPA")
    return n / (time.perf_counter() - t)


def main() -> None:
    """Galil round trips, QR and DR rates against the bare echo; print the figures."""
    from drivers.galil import Galil

    rounds, batch = 15, 2000
    echo_proc, line = _spawn([sys.executable, "-c", ECHO, "0"])
    polling_proc, polling_line = _spawn([sys.executable, "-c", ECHO, str(WINDOW)])
    emu_proc, emu_line = _spawn([sys.executable, "-m", "hil.cli", "emulate", "galil"])
    url = emu_line.split("url ")[1].rstrip(")\n")
    try:
        sock, polling_sock = _connect(line), _connect(polling_line)
        with Galil.open(url) as g:
            g.command("SH;JGA=5000;BGA")  # the servo and profiler are busy while we measure
            # This machine is shared and its speed drifts: interleave short batches of the
            # baseline and the emulator so both see the same conditions, then take medians.
            echo_rates, polling_rates, cmd_rates = [], [], []
            for _ in range(rounds):
                echo_rates.append(_echo_batch(sock, batch))
                polling_rates.append(_echo_batch(polling_sock, batch))
                cmd_rates.append(_driver_batch(g, batch))
            ratios = [c / e for c, e in zip(cmd_rates, echo_rates, strict=True)]
            polling_ratios = [c / e for c, e in zip(cmd_rates, polling_rates, strict=True)]
            m = 5000
            t = time.perf_counter()
            for _ in range(m):
                g.data_record()
            qr_rate = m / (time.perf_counter() - t)
            with g.data_record_stream(samples=2) as stream:
                time.sleep(10.0)
                stream.read_records()
                received, lost = stream.received, stream.lost
        sock.close()
        polling_sock.close()
    finally:
        emu_proc.terminate()
        emu_proc.wait(timeout=10)
        echo_proc.kill()
        polling_proc.kill()
    figures = {
        "mg_tpa_commands_per_s": round(statistics.median(cmd_rates)),
        "bare_echo_round_trips_per_s": round(statistics.median(echo_rates)),
        "ratio_to_bare_echo": round(statistics.median(ratios), 3),
        "ratio_min_max": [round(min(ratios), 3), round(max(ratios), 3)],
        "polling_echo_round_trips_per_s": round(statistics.median(polling_rates)),
        "ratio_to_polling_echo": round(statistics.median(polling_ratios), 3),
        "polling_ratio_min_max": [round(min(polling_ratios), 3), round(max(polling_ratios), 3)],
        "qr_records_per_s": round(qr_rate),
        "dr_n2_10s_received": received,
        "dr_n2_10s_lost": lost,
    }
    for k, v in figures.items():
        print(f"{k:32s} {v}")
    print(json.dumps(figures))


if __name__ == "__main__":
    main()
