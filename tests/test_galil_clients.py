"""The start-up sequences real clients send (digest §5.1), answered as the controller would.

gclib, EPICS and QCoDeS cannot be installed here (gclib needs Galil's native library), so
their sequences are replayed as the digest records them, over the same TCP and UDP links.
"""

from __future__ import annotations

import socket

from drivers.galil import Galil


def test_gclib_open_sequence(galil: Galil) -> None:
    info = galil.revision()
    assert info.startswith("DMC4030 Rev")
    for command in ("EO0", "CW1", "CFI"):
        galil.command(command)
    assert "IHA TCP PORT" in galil.command("TH")
    assert galil.command("WH") == "IHA"
    assert galil.command("MG _BN{Z10.0}").isdigit()
    assert galil.command("MG _CO") == "0.0000"
    assert galil.number("MG _TM") == 1000
    assert galil.command("TM?") == "1000"
    assert galil.command("TC1") == "0"
    assert int(galil.number("MG (_BGA=0)")) == 1  # GMotionComplete's poll


def test_epics_connect_sequence(galil: Galil, server) -> None:
    assert galil.command("WH").startswith("IH")
    assert galil.command("QZ").count(",") == 3
    galil.command("DR 0")
    galil.command("IHT=>-3")  # "close all other connections": the sender survives
    udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    udp.settimeout(2.0)
    try:
        udp.sendto(b"WH\r", (server.host, server.port))
        assert udp.recv(64).startswith(b"IH")
        model = galil.revision()
        assert model[5] == "3"  # EPICS reads the axis count from the 6th character
        assert "ETHERNET ADDRESS" in galil.command("TH")
        galil.number("MG _BN")
        galil.command("MG _CO")
        for n in range(1, 9):
            assert galil.command(f"MG{{Z10.0}}_AQ{n}") == "2"
        assert galil.command("ID").startswith("FW, DMC4030")
        galil.command("MG _XQ0")
        galil.command("HX0")
        galil.command("homeA=0;limdcA=256000")
        galil.download("#HOMEA\nhomeA=1\nEN")
        galil.command("XQ 0,0")
        galil.command("ACA=512000;DCA=512000;SPA=20000;limdcA=256000;nrmdcA=256000")
        galil.command("SH;PAA=1000")
        galil.command("BGA")
        galil.command("MG _BGA")
        galil.command("STA")
        galil.command("DR 2,1;CF B;CW 1")  # the UDP socket is handle B
        galil.command("BN;CF S;CW 2;IHT=>-1")
    finally:
        udp.close()


def test_viam_serial_sequence(pty_server) -> None:
    with Galil.open(pty_server.path) as g:
        g.command("EO 0")
        assert g.command("ID").splitlines()[0].startswith("FW, DMC4030")
        sequence = ("MOA", "MTA=1", "AGA=1", "LCA=-1", "ACA=256000", "DCA=256000", "SHA",
                    "PTA=1", "SPA=10000", "PAA=100", "STA")
        for command in sequence:
            g.command(command)
        assert g.stop_code("A") == 4
        assert g.number("TEA") == 0
        assert g.number("RPA") == 0
