"""The bridge's control loop: one scenario from start to its end or its trip.

Profiles to the Galil, force loop on the load cell, safety, recording.

Why position tracking (PT) at 100 Hz: in PT mode the host sends absolute targets whenever it
likes and the controller's profiler moves to each within AC/DC/SP while its own 1 kHz servo
closes the loop in between, so a late or lost setpoint costs smoothness, never a runaway;
contour mode would need an unbroken stream of fixed-interval segments (an underrun stops the
axis) for coordination this stand does not need. 100 Hz is 400 times the 0.25 Hz motion —
the commanded sine is smooth to 0.01 % of stroke — while one command line per cycle
(``PAB=…;OFC=…``, two replies) keeps the link below 2 % busy and leaves the loop time to read
both DAQ cards and the data record every cycle, which the force loop and the supervisor need.
"""

from __future__ import annotations

import contextlib
import logging
import time
import traceback
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from drivers import warm_up
from drivers.errors import ConnectionLost, DeviceTimeout
from drivers.galil import GalilError
from drivers.ni6259 import AcquisitionType, ThermocoupleType
from drivers.streams import SampleBlock, Stream
from hil.records.recording import Recorder
from hil.scenario.config import Scenario
from hil.stand.assembly import Bench
from hil.stand.force_loop import ForceLoop
from hil.stand.safety import Supervisor, Trip
from hil.stand.stop import EXIT_COMPLETE, StopGuard, safe_stop
from hil.stand.supply import torque_limits
from hil.stand.watchdog import HEARTBEAT, Watchdog

log = logging.getLogger(__name__)

SETPOINT_CHANNELS = ("position_setpoint", "force_setpoint", "load_command")
SETPOINT_UNITS = ("m", "N", "V")


#: Before a run the driven actuator goes to the profile's first position at this speed
#: (counts/s: 10 mm/s), unless it is already within the tolerance (counts: 0.1 mm) ...
START_SPEED = 20000
START_TOLERANCE = 200
#: ... polling the controller this often (s), and giving up this long (s) after the move
#: should have ended
START_POLL = 0.05
START_GRACE = 5.0


class StartMoveTimeout(RuntimeError):
    """The driven actuator did not reach the profile's start: the stand is not as it should be."""


#: Setpoints below this are not judged for the load's relative error (a few newtons of
#: load-cell noise would be a large fraction of them).
FORCE_JUDGED_N = 20.0


@dataclass
class RunResult:
    """How a run ended and what it measured."""
    scenario: str
    end: str  # "complete", or the trip kind
    reason: str
    exit_code: int
    t_end: float
    recording: str | None
    samples: dict[str, int] = field(default_factory=dict)
    tracking_rms_m: float = float("nan")
    tracking_max_m: float = float("nan")
    force_rms_n: float = float("nan")
    #: the load's largest error at a held setpoint, as a fraction of it (the paper's load
    #: profiles hold a force through every stroke reversal)
    force_peak_fraction: float = float("nan")
    peak_current: float = 0.0
    peak_housing: float = float("nan")
    loop_jitter_ms: dict[str, float] = field(default_factory=dict)
    wall_seconds: float = 0.0
    #: why a real-time run on an emulated stand did not keep time ("" when it did)
    degraded: str = ""
    #: the traceback of a failure of the bridge itself ("" otherwise)
    detail: str = ""
    #: stand time the test actuator failed at, in a run to failure that reached it
    failure_time: float | None = None

    def as_dict(self) -> dict:
        """The result as a plain dict (for JSON)."""
        return dict(self.__dict__)


class StandRun:
    """Runs ``scenario`` on ``bench``; ``status`` gets a dict of figures about once a second."""

    def __init__(self, scenario: Scenario, bench: Bench, recorder: Recorder | None = None,
                 status: Callable[[dict], None] | None = None) -> None:
        self.sc = scenario
        self.bench = bench
        self.recorder = recorder
        self.status = status
        stand = scenario.stand
        self.axes = stand.axes
        self.scales = stand.scales
        self.actuator = scenario.actuator
        self.test_axis = self.axes.of(scenario.actuator)
        self.load_axis = self.axes.load
        self.supervisor = Supervisor(scenario.safety)
        galil = stand.galil
        self.watchdog = Watchdog(self.axes.nominal + self.axes.faulty, self.load_axis,
                                 galil.error_limit, galil.watchdog_ms)
        #: True once the controller's own protection (OE, the watchdog thread) is running
        self._armed = False
        self.blocks: dict[str, list[SampleBlock]] = {}
        self.keep_blocks = False  # tests keep the live blocks to compare with the recording
        #: every measured block also goes here (the online diagnoser); it must be quick
        self.on_block: Callable[[SampleBlock], None] | None = None
        #: on real links, the scenario's sensor faults for what is recorded and reasoned on
        self.injector = None

    # -- setup ------------------------------------------------------------------------------

    def _setup(self, guard: StopGuard) -> None:
        g = self.bench.galil
        cfg = self.sc.stand.galil
        load = self.load_axis
        g.command("AB")  # any motion and program from before stops now
        g.command("MO")
        g.command(cfg.gains)
        g.command(cfg.profiler)
        g.command(torque_limits(cfg, self.axes.nominal + self.axes.faulty + self.axes.load))
        # the load axis holds force, not position: no servo gains, its command is OF
        g.command(f"KP{load}=0;KD{load}=0;KI{load}=0;OF{load}=0")
        # the controller's own protection before any motor is on (see hil.stand.watchdog). The
        # watchdog thread only on the real-time clock: in lockstep the controller's time is
        # the host's, so a host that stops stops the controller with it and the watchdog
        # could never fire (it would only cost the emulator forty wake-ups a stand second)
        g.command(self.watchdog.protection())
        g.command(f"{HEARTBEAT}=0")
        if self.bench.clock.realtime:
            g.download(self.watchdog.program())
            g.command(self.watchdog.start())
        self._armed = True
        if guard.requested is not None:
            return  # the loop answers it before anything moves
        g.command("SH")
        self._to_start(guard)
        g.command(f"PT{self.axes.nominal}=1;PT{self.axes.faulty}=1")
        self._couple(self.sc.actuator)
        daq = self.sc.stand.daq
        low = self.bench.daq.task(Stream.DAQ_LOW)
        d = daq.low
        low.ai_channels.add_ai_voltage_chan(f"{d.device}/{d.load_cell}", "load_cell",
                                            min_val=-10.0, max_val=10.0)
        for name, ai in d.thermocouples.items():
            low.ai_channels.add_ai_thrmcpl_chan(f"{d.device}/{ai}", name, 0.0, 200.0,
                                                thermocouple_type=ThermocoupleType.T,
                                                cjc_val=d.cold_junction)
        low.timing.cfg_samp_clk_timing(d.rate, sample_mode=AcquisitionType.CONTINUOUS)
        high = self.bench.daq.task(Stream.DAQ_HIGH)
        h = daq.high
        span = h.accelerometer_range
        for name, ai in h.accelerometers.items():
            high.ai_channels.add_ai_voltage_chan(f"{h.device}/{ai}", name, min_val=-span,
                                                 max_val=span)
        high.timing.cfg_samp_clk_timing(h.rate, sample_mode=AcquisitionType.CONTINUOUS)
        self.tasks = [low, high]
        clock = self.bench.clock
        # on the real-time clock every device's clock is put on the host's (lockstep has one
        # clock): the controller's sample counter is read before its records start, so none
        # of them is older than the reading the unwrap starts from
        before = clock.now()
        ticks = int(g.number("MG TIME")) if clock.realtime else 0
        at = (before + clock.now()) / 2
        self.dr = g.data_record_stream(samples=cfg.data_record_samples,
                                       background=clock.realtime)
        if clock.realtime:
            self.dr.align(ticks, at)
        for task in self.tasks:
            before = clock.now()
            task.start()
            if clock.realtime:
                task.align((before + clock.now()) / 2)

    def _to_start(self, guard: StopGuard) -> None:
        """The driven actuator to the profile's first position, slowly.

        Before the load is coupled and before the run's clock starts.

        Why: a stand is left where its last run stopped — mid-stroke after a trip, a
        signal or the watchdog — and position tracking would take the profile's first
        target as a step. Profiled at the controller's full speed with the torque limit's
        share of the supply, that step lags by nearly ER and, with a load on, past it: the
        run would end at its first cycle with an off-on-error.
        """
        g, clock = self.bench.galil, self.bench.clock
        axis = self.test_axis
        target = round(self.sc.profile.position(0.0) * self.scales.counts_per_metre)
        distance = abs(target - g.number(f"MG _TP{axis}"))
        if distance <= START_TOLERANCE:
            return
        g.command(f"SP{axis}={START_SPEED};PA{axis}={target};BG{axis}")
        deadline = clock.now() + distance / START_SPEED + START_GRACE
        k = 0
        while guard.requested is None:
            k += 1
            clock.sleep_until(clock.now() + START_POLL)
            g.command(f"{HEARTBEAT}={-k}")  # the controller's watchdog sees the host alive
            if not g.number(f"MG _BG{axis}"):
                break
            if clock.now() > deadline:
                allowed = distance / START_SPEED + START_GRACE
                raise StartMoveTimeout(f"axis {axis} did not reach the profile's start "
                                       f"({target} counts) in {allowed:.1f} s")
        g.command(self.sc.stand.galil.profiler)  # the profile's own speed again
        self._loop_state.start = clock.now()

    def _couple(self, actuator: str) -> None:
        """Move the load to ``actuator``: electromagnet off, then on at the other one."""
        g = self.bench.galil
        outputs = self.sc.stand.coupling_outputs
        g.command(f"CB {outputs.nominal};CB {outputs.faulty}")
        g.command(f"SB {outputs.of(actuator)}")
        self.actuator = actuator
        self.test_axis = self.axes.of(actuator)

    def _teardown(self) -> None:
        """The acquisition closed (the stand itself was stopped by the safe stop)."""
        for task in getattr(self, "tasks", []):
            with contextlib.suppress(Exception):
                task.close()
        if getattr(self, "dr", None) is not None:
            with contextlib.suppress(Exception):
                self.dr.close()

    # -- the loop -----------------------------------------------------------------------------

    def _keep(self, block: SampleBlock | None) -> SampleBlock | None:
        """Record, keep and hand on ``block``; the loop gets it back as the sensors gave it.

        On real links a scenario's sensor faults are applied to what is recorded and reasoned on
        (:mod:`hil.stand.injection`), never to what the loop and the supervisor act on.
        """
        if block is None or block.n_samples == 0:
            return None
        shown = block
        if self.injector is not None:
            event = self.recorder.event if self.recorder is not None else None
            shown = self.injector.apply(block, event)
        if self.recorder is not None:
            self.recorder.add(shown)
        if self.keep_blocks:
            self.blocks.setdefault(shown.stream, []).append(shown)
        if self.on_block is not None:
            self.on_block(shown)
        return block

    def run(self, guard: StopGuard | None = None) -> RunResult:
        """Set up, run the loop, and stop the stand through the one safe stop.

        :func:`~hil.stand.stop.safe_stop`, whatever ended it: the supervisor, the profile's end, a
        signal (``guard``) or an exception from any part the loop calls (drivers, recorder,
        reasoning).
        """
        guard = guard or StopGuard()
        self._loop_state = _LoopState()
        warm_up()  # the drivers' compiled codecs, before the loop's first deadline
        self._loop_state.t0_wall = time.perf_counter()
        self._loop_state.start = self.bench.clock.now()
        trip: Trip | None
        with guard.arming():
            try:
                self._setup(guard)
                trip = self._loop(guard)
            except (ConnectionLost, DeviceTimeout) as exc:  # worth a reconnect to stop it
                what = "during setup" if not self._armed else "lost"
                trip = Trip("link", f"Galil link {what}: {exc}")
            except StartMoveTimeout as exc:
                trip = Trip("controller", str(exc))
            except GalilError as exc:  # the controller answered, and refused
                trip = Trip("controller", f"the controller refused a command: {exc}")
            except BaseException as exc:  # every end goes through the stop
                trip = Trip("fault", f"{type(exc).__name__}: {exc}",
                            detail="".join(traceback.format_exception(exc)))
            return self._finish(trip)

    def _loop(self, guard: StopGuard) -> Trip | None:
        sc, clock, g = self.sc, self.bench.clock, self.bench.galil
        st = self._loop_state
        prof = sc.profile
        counts_per_m = self.scales.counts_per_metre
        vpn = self.scales.load_volts_per_newton
        cell = self.scales.load_cell_volts_per_newton
        amps_per_volt = 1.0 / self.scales.current_monitor_volts_per_amp
        dt = 1.0 / sc.control_rate
        n_cycles = round(prof.duration * sc.control_rate)
        lateness = st.lateness
        loop = ForceLoop(vpn, dt, efficiency=self.scales.load_screw_efficiency,
                         friction=self.scales.load_friction)
        x_before = prof.position(0.0)
        force = 0.0
        housings: dict[str, float] = {}
        start = st.start
        last_status = -1.0
        switches = list(sc.coupling)
        heartbeat = HEARTBEAT
        beyond = False  # the measured load is outside the stand's range (one event each time)
        #: a profile fed from outside (a live flight) says when its source has failed
        source_fault = getattr(prof, "fault", None)
        for k in range(1, n_cycles + 1):
            if guard.requested is not None:
                return Trip("operator", f"stopped by {guard.requested}")
            t_cmd = start + (k - 1) * dt
            if source_fault is not None and (why := source_fault(t_cmd - start)):
                return Trip("aircraft", f"aircraft link: {why}")
            if switches and t_cmd - start >= switches[0][0]:
                self._switch_coupling(t_cmd, switches.pop(0)[1], loop)
            x = prof.position(t_cmd - start)
            # the commanded velocity, from the last cycle: a live profile plays each sample
            # once, in order, and cannot be asked ahead
            target = prof.force(t_cmd - start)
            volts = loop.command(target, force, (x - x_before) / dt)
            x_before = x
            f_set = loop.setpoint
            # a held setpoint (not slewing toward a new load) is what the load error is
            # judged on: the stroke reversals, where the load actuator changes direction
            held = f_set == target and abs(f_set) >= FORCE_JUDGED_N
            g.command(f"PA{self.test_axis}={round(x * counts_per_m)};"
                      f"OF{self.load_axis}={volts:.4f};{heartbeat}={k % 1000000}")
            self._keep(SampleBlock(Stream.SETPOINTS, t_cmd, None, SETPOINT_CHANNELS, SETPOINT_UNITS,
                                   np.array([[x, f_set, volts]]), np.array([t_cmd])))
            t = start + k * dt
            clock.sleep_until(t)
            st.t = t
            if clock.realtime:
                late = clock.now() - t
                lateness.append(late)
                trip = self.supervisor.paced(t, late, self.bench.emulated)
                if trip is not None:
                    return trip
            low, record = self._read_streams(k, t)
            currents, positions, stop_code = self._latest_of(record, amps_per_volt,
                                                             counts_per_m)
            if low is not None:
                means = _means(low, ("load_cell", "tc_housing_nominal", "tc_housing_faulty"))
                force = means[0] / cell
                beyond = self._judge_load(t, force, f_set, held, beyond)
                housings["tc_housing_nominal"], housings["tc_housing_faulty"] = means[1:]
            trip = self.supervisor.check(t, currents, housings, positions)
            if trip is None and stop_code is not None:
                trip = self.supervisor.controller_stopped(self.test_axis, stop_code)
            if self.recorder is not None:
                self.recorder.tick(t)
            if self.status is not None and t - last_status >= 1.0:
                last_status = t
                self.status({"t": t - start, "duration": prof.duration, "force": force,
                             "housings": dict(housings), "currents": currents,
                             "positions": positions})
            if trip is not None:
                return trip
        return None

    def _switch_coupling(self, t_cmd: float, actuator: str, loop: ForceLoop) -> None:
        """Move the load's coupling to ``actuator``.

        The old test actuator to rest, the new coupling engaged at zero force.
        """
        self.bench.galil.command(f"PA{self.test_axis}=0")
        self._couple(actuator)
        loop.reset()
        if self.recorder is not None:
            self.recorder.event(t_cmd, "coupling", f"load coupled to the {actuator} "
                                f"actuator (axis {self.test_axis})")

    def _read_streams(self, k: int, t: float) -> tuple[SampleBlock | None, SampleBlock | None]:
        """Every stream's new samples, kept and counted.

        The supervisor is told which stream delivered (on the first cycle every stream counts as
        fed: its silence is timed from the start). Returns the low-rate card's block and the data
        record's.
        """
        low, high = (self._keep(task.read_block(timeout=0.0)) for task in self.tasks)
        record = self._keep(self.dr.read_block())
        samples = self._loop_state.samples
        for name, block in ((Stream.DAQ_LOW, low), (Stream.DAQ_HIGH, high),
                            (Stream.DATA_RECORD, record)):
            if block is not None:
                samples[name] = samples.get(name, 0) + block.n_samples
                self.supervisor.fed(name, t)
            elif k == 1:
                self.supervisor.fed(name, t)
        return low, record

    def _latest_of(self, record: SampleBlock | None, amps_per_volt: float,
                   counts_per_m: float) -> tuple[list[float] | None, dict[str, float],
                                                 int | None]:
        """From the newest data record: currents, positions and the test axis's stop code.

        The three motor currents, the test actuators' positions and the test axis's stop code (None,
        empty, None without a record).
        """
        if record is None:
            return None, {}, None
        last = record.data[-1]
        currents = [last[record.channels.index(f"{a}.analog_in")] * amps_per_volt
                    for a in (self.axes.nominal, self.axes.faulty, self.load_axis)]
        positions = {role: last[record.channels.index(f"{self.axes.of(role)}.motor_position")]
                     / counts_per_m for role in ("nominal", "faulty")}
        stop_code = int(last[record.channels.index(f"{self.test_axis}.stop_code")])
        return currents, positions, stop_code

    def _judge_load(self, t: float, force: float, f_set: float, held: bool,
                    beyond: bool) -> bool:
        """The load error against its setpoint, and an event when the load leaves its range.

        An event each time the measured load leaves the stand's range; returns whether it is now
        beyond it.
        """
        st = self._loop_state
        if f_set:
            st.force_err.append(force - f_set)
        if held:
            st.force_peak = max(st.force_peak, abs(force - f_set) / abs(f_set))
        load_range = self.scales.load_range
        if (abs(force) > load_range) != beyond:
            beyond = not beyond
            if beyond and self.recorder is not None:
                self.recorder.event(t, "load.range", f"measured load {force:+.0f} N "
                                    f"is beyond the stand's ±{load_range:g} N")
        return beyond

    def _finish(self, trip: Trip | None) -> RunResult:
        """The safe stop, then the recording's end and the result (every end comes here)."""
        st = self._loop_state
        g = self.bench.galil
        now = st.t if st.t is not None else self.bench.clock.now()
        outcome = safe_stop(g, self.load_axis,
                            self.axes.nominal + self.axes.faulty + self.axes.load,
                            reconnect=trip is not None and trip.kind == "link")
        if not outcome.confirmed:
            held = ("what holds the stand now: "
                    + self.watchdog.describe(self.bench.clock.realtime)
                    if self._armed else
                    "nothing had been armed on the controller")
            trip = Trip(trip.kind if trip is not None else "link",
                        (trip.reason + "; " if trip is not None else "")
                        + f"{outcome.detail}; {held}",
                        detail=trip.detail if trip is not None else "", unsafe=True)
        self._teardown()
        if trip is None:
            end, reason, code = "complete", "profile complete", EXIT_COMPLETE
        else:
            end, reason, code = trip.kind, trip.reason, trip.exit_code
        self._record_end(now, trip, reason)
        result = RunResult(self.sc.name, end, reason, code, now - st.start,
                           str(self.recorder.path) if self.recorder else None, st.samples,
                           peak_current=self.supervisor.peak_current,
                           peak_housing=self.supervisor.peak_temperature,
                           wall_seconds=time.perf_counter() - st.t0_wall,
                           degraded=self.supervisor.degraded,
                           detail=trip.detail if trip is not None else "",
                           failure_time=now if trip is not None and trip.kind == "failure"
                           else None)
        if st.force_err:
            result.force_rms_n = float(np.sqrt(np.mean(np.square(st.force_err))))
            result.force_peak_fraction = st.force_peak
        if st.lateness:
            ms = np.array(st.lateness) * 1e3
            result.loop_jitter_ms = {p: float(np.percentile(ms, q))
                                     for p, q in (("p50", 50), ("p99", 99), ("max", 100))}
        return result

    def _record_end(self, now: float, trip: Trip | None, reason: str) -> None:
        """The end's events; a recorder that is what failed cannot take them, and says so."""
        if self.recorder is None:
            return
        try:
            if trip is not None:
                self.recorder.event(now, f"safety.{trip.kind}", trip.reason)
            if self.supervisor.degraded:
                self.recorder.event(now, "run.degraded", self.supervisor.degraded)
            self.recorder.event(now, "run.end", reason)
        except Exception as exc:  # the stand is stopped; the recording is lost
            log.error("the recording could not take the run's end: %s", exc)


@dataclass
class _LoopState:
    """What the loop accumulates, kept where :meth:`StandRun._finish` finds it on any end."""

    start: float = 0.0
    t0_wall: float = 0.0
    t: float | None = None
    samples: dict[str, int] = field(default_factory=dict)
    force_err: list[float] = field(default_factory=list)
    force_peak: float = 0.0  # largest |F − F_set| / |F_set| at a held setpoint
    lateness: list[float] = field(default_factory=list)


def _means(block: SampleBlock, channels: tuple[str, ...]) -> list[float]:
    """Mean of each channel over the block, skipping the NaNs a transfer gap leaves.

    The plain mean first, as a sum of every column over the count (what ``mean`` computes,
    at a fraction of its call cost): a block almost never has a gap, and ``nanmean`` costs
    ten times as much on every one of the loop's hundred cycles a second.
    """
    columns = [block.channels.index(c) for c in channels]
    sums = block.data.sum(axis=0).tolist()
    means = [sums[c] / block.data.shape[0] for c in columns]
    if any(m != m for m in means):
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # a column that is all NaN
            means = np.nanmean(block.data[:, columns], axis=0).tolist()
    return means


def tracking_error(blocks: dict[str, list[SampleBlock]], axis: str | list[tuple[float, str]],
                   counts_per_m: float, start: float = 1.0) -> tuple[float, float]:
    """RMS and max of (measured − commanded) position of the driven test axis.

    From recorded streams. ``axis`` is one axis, or the driven axis from each stand time on (a
    ``[[coupling]]`` switch moves the profile to the other actuator); each stretch is judged from
    ``start`` seconds after it begins, the new actuator's own settling.
    """
    from drivers.streams import concatenate

    rec = concatenate(blocks[Stream.DATA_RECORD])
    sp = concatenate(blocks[Stream.SETPOINTS])
    t = rec.times()
    cmd = np.interp(t, sp.times(), sp.column("position_setpoint"))
    schedule = [(0.0, axis)] if isinstance(axis, str) else sorted(axis)
    errors = []
    for n, (t_from, name) in enumerate(schedule):
        t_to = schedule[n + 1][0] if n + 1 < len(schedule) else np.inf
        keep = (t > t[0] + t_from + start) & (t < t[0] + t_to)
        x = rec.column(f"{name}.motor_position")[keep] / counts_per_m
        errors.append(x - cmd[keep])
    err = np.concatenate(errors)
    if not err.size:  # a run shorter than the settling time: nothing to judge
        return float("nan"), float("nan")
    return float(np.sqrt(np.mean(err ** 2))), float(np.max(np.abs(err)))
