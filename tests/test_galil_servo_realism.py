"""The emulated servo behaves as a servo, in lockstep on the default plant that
``hil emulate galil`` serves: TE lags while the axis accelerates, a stop never passes the
target of a move already stopping short of it, PA/RP after a stop say where the profiler
stopped, RS clears the position counters, gearing moves a follower, FI and HM end on the
encoder's index."""

from __future__ import annotations

from emulators.galil import DMC4030, LocalLink
from emulators.galil.servo import INDEX_COUNTS


class Bench:
    """A controller on its built-in plant, stepped by hand."""

    def __init__(self) -> None:
        self.ctl = DMC4030()
        self.link = LocalLink(self.ctl)
        self.t = 0.0

    def __call__(self, line: str) -> str:
        reply = self.link.command(line)
        assert not reply.startswith(b"?"), (line, self.link.command("TC1"))
        return reply.decode().strip().rstrip(":").strip()

    def number(self, line: str) -> float:
        return float(self(line))

    def run(self, seconds: float) -> None:
        self.t += seconds
        self.ctl.advance_to(self.t)

    def until(self, done, limit: float = 30.0) -> None:
        for _ in range(int(limit * 1024)):
            if done():
                return
            self.run(1 / 1024)
        raise AssertionError("condition not reached")


def test_position_error_lags_while_accelerating() -> None:
    b = Bench()
    b("SH")
    b("SPA=100000;ACA=1000000;DCA=1000000")
    b("PAA=8000;BGA")
    errors = []
    for _ in range(50):
        b.run(0.002)
        errors.append(b.number("TEA"))
    assert max(errors) > 20  # counts behind the profiler, as a real axis is
    b.run(1.0)
    assert abs(b.number("TEA")) <= 2


def test_stop_in_the_final_slowdown_does_not_pass_the_target() -> None:
    b = Bench()
    b("SH")
    b("SPA=20000")
    b("PAA=8000;BGA")
    b.until(lambda: b.ctl.axes[0].final_decel)
    b("STA")
    b.run(1.0)
    assert b.number("RPA") == 8000
    assert b.number("SCA") == 4


def test_pa_after_a_stop_reads_where_the_profiler_stopped() -> None:
    b = Bench()
    b("SH")
    b("PRA=50000;BGA")
    b.run(0.3)
    b("STA")
    b.run(1.0)
    stopped = b.number("RPA")
    assert 0 < stopped < 50000
    assert b.number("PAA=?") == stopped
    b("PAA=100")  # a new target reads back as set
    assert b.number("PAA=?") == 100


def test_reset_clears_the_position_counters() -> None:
    b = Bench()
    b("SH")
    b("PRA=3000;BGA")
    b.run(1.0)
    assert abs(b.number("TPA") - 3000) <= 2
    b("RS")
    b.run(0.05)
    assert b.number("TPA") == 0 and b.number("RPA") == 0 and b.number("TEA") == 0


def test_gearing_moves_the_follower() -> None:
    b = Bench()
    b("SH")
    b("GA ,CA")  # B follows A's commanded position
    b("GR ,-2")
    b("PRA=4000;BGA")
    b.run(1.0)
    assert b.number("RPB") == -8000
    assert abs(b.number("TPB") + 8000) <= 3
    b("GA ,N")
    b("PRA=1000;BGA")
    b.run(1.0)
    assert b.number("RPB") == -8000  # ungeared: B stays


def test_find_index_defines_the_index_as_zero() -> None:
    b = Bench()
    b("SH")
    b("DPA=1500")  # the encoder's raw count is still 0; its next index is one turn on
    b("HVA=4000")
    b("FIA;BGA")
    b.until(lambda: b.number("SCA") == 10, limit=5.0)
    b.run(0.3)
    assert abs(b.number("TPA")) < 100  # stopped just past the index, which is 0
    assert INDEX_COUNTS == 4000


def test_home_ends_on_the_index_after_the_switch() -> None:
    b = Bench()
    b("SH")
    b("HVA=4000")
    b("HMA;BGA")
    b.until(lambda: b.number("SCA") == 10, limit=20.0)
    b.run(0.3)
    assert abs(b.number("TPA")) < 100
