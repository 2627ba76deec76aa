"""The `hil emulate galil` and `hil galil` commands, as a user runs them."""

from __future__ import annotations

import re
import subprocess
import sys

from hil.cli import main


def test_emulate_then_terminal(tmp_path) -> None:
    proc = subprocess.Popen(
        [sys.executable, "-m", "hil.cli", "emulate", "galil", "--listen", "127.0.0.1:0", "--pty"],
        stdout=subprocess.PIPE, text=True,
    )
    try:
        first = proc.stdout.readline()
        url = re.search(r"url (socket://\S+)\)", first).group(1)
        pty_path = proc.stdout.readline().split()[-1]
        out = subprocess.run(
            [sys.executable, "-m", "hil.cli", "galil", url, "MG _BV", "SH;PRA=100;BGA", "bg"],
            capture_output=True, text=True, timeout=30,
        )
        assert out.stdout.splitlines() == ["3.0000", ":"]
        assert "TC 1 Unrecognized command" in out.stderr
        assert out.returncode == 1
        assert main(["galil", pty_path, "WH"]) == 0
    finally:
        proc.terminate()
        proc.wait(timeout=10)


def test_terminal_reports_unreachable_controller(capsys) -> None:
    assert main(["galil", "socket://127.0.0.1:1", "TP", "--timeout", "1"]) == 2
    assert "cannot open" in capsys.readouterr().err



def test_run_rtf_needs_a_known_load(capsys) -> None:
    assert main(["run", "rtf", "--load", "+45lb"]) == 2
    assert "--load must be one of" in capsys.readouterr().err
