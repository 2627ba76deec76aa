"""Read-only checks against a real DMC-40x0 named by HIL_GALIL_URL (skipped otherwise).

Nothing here moves a motor: it reads identity, geometry, positions and one data record.
"""

from __future__ import annotations

import os

import pytest

from drivers.galil import Galil, GalilCommandError

URL = os.environ.get("HIL_GALIL_URL")
pytestmark = [
    pytest.mark.hardware,
    pytest.mark.skipif(not URL, reason="set HIL_GALIL_URL to test a real controller"),
]


def test_real_controller_identity_and_record() -> None:
    with Galil.open(URL) as g:
        assert g.revision().startswith("DMC")
        n_axes = int(g.number("MG _BV"))
        geometry = [int(v) for v in g.values("QZ")]
        assert geometry[0] == n_axes
        rec = g.data_record()
        assert len(rec.axes) == n_axes
        assert rec.axes["A"].motor_position == pytest.approx(g.position("A"), abs=1000)
        with pytest.raises(GalilCommandError) as err:
            g.command("bg")
        assert err.value.code == 1
