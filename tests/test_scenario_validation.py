"""Broken scenario files: each is refused with exit status 2 and ``FILE: key: what is wrong``,
no traceback, and nothing reaches the stand (its addresses listen and must see no one)."""

from __future__ import annotations

import contextlib
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from hil.cli import main


@pytest.fixture(scope="module")
def listeners():
    """Stand-ins for a real controller and a real CAN server: sockets that only listen."""
    socks = []
    for _ in range(2):
        s = socket.create_server(("127.0.0.1", 0))
        s.setblocking(False)
        socks.append(s)
    yield socks
    accepted = 0
    for s in socks:
        with contextlib.suppress(BlockingIOError):  # nothing waiting is the pass
            s.accept()
            accepted += 1
        s.close()
    assert accepted == 0, "a refused scenario opened a link to the stand"


def base(listeners) -> dict[str, dict[str, str]]:
    galil, can = (s.getsockname()[1] for s in listeners)
    return {
        "": {"name": '"matrix"', "seed": "1", "actuator": '"faulty"'},
        "profile": {"shape": '"sine"', "amplitude": "0.04", "frequency": "0.25",
                    "motion": "0.0", "load": "133.4", "duration": "60.0"},
        "stand.links": {"galil": f'"socket://127.0.0.1:{galil}"',
                        "daq": f'"can:remote:ws://127.0.0.1:{can}/"'},
    }


def emit(tables: dict[str, dict[str, str] | str], tail: str = "") -> str:
    lines = [f"{k} = {v}" for k, v in tables.get("", {}).items()]
    for name, body in tables.items():
        if name == "":
            continue
        if isinstance(body, str):  # a key that is not a table
            lines.append(f"{name} = {body}")
            continue
        lines.append(f"\n[{name}]")
        lines += [f"{k} = {v}" for k, v in body.items()]
    return "\n".join(lines) + "\n" + tail


# (what is wrong, the key the message must name, edits) — an edit is (table, key, raw value),
# a value of None deletes the key, a key of None replaces or deletes the whole table;
# "+" appends raw TOML at the end.
CASES = [
    ("no profile", "profile", [("profile", None, None)]),
    ("profile not a table", "profile", [("profile", None, "5")]),
    ("unknown shape", "profile.shape", [("profile", "shape", '"zigzag"')]),
    ("misspelt key", "profile.amplitde", [("profile", "amplitde", "0.03")]),
    ("amplitude a string", "profile.amplitude", [("profile", "amplitude", '"40mm"')]),
    ("amplitude nan", "profile.amplitude", [("profile", "amplitude", "nan")]),
    ("amplitude inf", "profile.amplitude", [("profile", "amplitude", "inf")]),
    ("amplitude negative", "profile.amplitude", [("profile", "amplitude", "-0.01")]),
    ("amplitude past travel", "profile.amplitude", [("profile", "amplitude", "0.049")]),
    ("frequency zero", "profile.frequency", [("profile", "frequency", "0")]),
    ("duration negative", "profile.duration", [("profile", "duration", "-5.0")]),
    ("duration a boolean", "profile.duration", [("profile", "duration", "true")]),
    ("no duration", "profile.duration", [("profile", "duration", None)]),
    ("load 1e9 N", "profile.load", [("profile", "load", "1e9")]),
    ("load a word", "profile.load", [("profile", "load", '"heavy"')]),
    ("negative motion", "profile.motion", [("profile", "motion", "-1.0")]),
    ("negative seed", "seed", [("", "seed", "-1")]),
    ("fractional seed", "seed", [("", "seed", "1.5")]),
    ("load axis driven", "actuator", [("", "actuator", '"load"')]),
    ("control rate 5 kHz", "control_rate", [("", "control_rate", "5000.0")]),
    ("unknown top key", "durration", [("", "durration", "60.0")]),
    ("abort at 1000 °C", "safety.temperature_abort",
     [("safety", "temperature_abort", "1000.0")]),
    ("zero current limit", "safety.current_limit", [("safety", "current_limit", "0.0")]),
    ("current past the amplifiers", "safety.current_limit",
     [("safety", "current_limit", "100.0")]),
    ("travel past the stroke", "safety.travel_limit", [("safety", "travel_limit", "0.5")]),
    ("is_end a string", "safety.temperature_is_end",
     [("safety", "temperature_is_end", '"yes"')]),
    ("misspelt safety key", "safety.stal_timeout", [("safety", "stal_timeout", "1.0")]),
    ("abort past the failure, no failure end", "safety.temperature_abort",
     [("safety", "temperature_abort", "95.0")]),
    ("torque limits past the 6 A supply", "stand.galil.torque_limit",
     [("stand.galil", "torque_limit", "{ test = 5.5, load = 1.2 }")]),
    ("a supply the torque limits exceed", "stand.galil.torque_limit",
     [("safety", "current_limit", "4.0")]),
    ("no torque for the test axis", "stand.galil.torque_limit.test",
     [("stand.galil", "torque_limit", "{ test = 0.0 }")]),
    ("axis E on a 4030", "stand.axes.faulty", [("stand.axes", "faulty", '"E"')]),
    ("two actuators one axis", "stand.axes", [("stand.axes", "nominal", '"B"')]),
    ("misspelt stand key", "stand.galil.gians", [("stand.galil", "gians", '"KP 1"')]),
    ("gains past 80 characters", "stand.galil.gains",
     [("stand.galil", "gains", '"' + "KP 12,12;" * 10 + '"')]),
    ("DR every sample", "stand.galil.data_record_samples",
     [("stand.galil", "data_record_samples", "1")]),
    ("zero counts per metre", "stand.scales.counts_per_metre",
     [("stand.scales", "counts_per_metre", "0.0")]),
    ("5 MS/s card", "stand.daq.low.rate", [("stand.daq.low", "rate", "5.0e6")]),
    ("no such input", "stand.daq.low.load_cell", [("stand.daq.low", "load_cell", '"ai99"')]),
    ("range the 6259 lacks", "stand.daq.high.accelerometer_range",
     [("stand.daq.high", "accelerometer_range", "3.0")]),
    ("unknown DAQ link", "stand.links.daq", [("stand.links", "daq", '"usb:thing"')]),
    ("empty Galil address", "stand.links.galil", [("stand.links", "galil", '""')]),
    ("coupling after the end", "coupling[1].at",
     [("+", None, '[[coupling]]\nat = 100.0\nactuator = "nominal"\n')]),
    ("coupling to the load", "coupling[1].actuator",
     [("+", None, '[[coupling]]\nat = 10.0\nactuator = "load"\n')]),
    ("a component fault on a real stand", "fault[1]",
     [("+", None, '[[fault]]\nkind = "jam"\nactuator = "faulty"\n')]),
]
#: Faults are for an emulated stand, so these run on one (and must not start it).
EMULATED_CASES = [
    ("unknown fault kind", "fault[1].kind", '[[fault]]\nkind = "meltdown"\n'),
    ("no such sensor", "fault[1].sensor", '[[fault]]\nkind = "bias"\nsensor = "tc_nowhere"\n'),
    ("jam on a sensor", "fault[1].sensor",
     '[[fault]]\nkind = "jam"\nactuator = "faulty"\nsensor = "load_cell"\n'),
    ("onset nan", "fault[1].onset", '[[fault]]\nkind = "jam"\nonset = nan\n'),
]


def build(listeners, edits) -> str:
    tables: dict = {k: dict(v) for k, v in base(listeners).items()}
    tail = ""
    for table, key, value in edits:
        if table == "+":
            tail += value
        elif key is None:
            if value is None:
                tables.pop(table, None)
            else:
                tables[table] = value
        elif value is None:
            tables[table].pop(key, None)
        else:
            tables.setdefault(table, {})[key] = value
    return emit(tables, tail)


def refused(path: Path, key: str, err: str, code: int) -> None:
    assert code == 2, err
    assert "Traceback" not in err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert lines and all(ln.startswith(f"error: {path}: ") for ln in lines), err
    assert any(ln.startswith(f"error: {path}: {key}: ") for ln in lines), err


@pytest.mark.parametrize(("what", "key", "edits"), CASES, ids=[c[0] for c in CASES])
def test_a_broken_scenario_is_refused(listeners, tmp_path, capsys, what, key, edits) -> None:
    path = tmp_path / "broken.toml"
    path.write_text(build(listeners, edits))
    code = main(["run", str(path), "--speed", "1", "--out", str(tmp_path)])
    refused(path, key, capsys.readouterr().err, code)
    assert not list(tmp_path.glob("*.tdms"))


@pytest.mark.parametrize(("what", "key", "tail"), EMULATED_CASES,
                         ids=[c[0] for c in EMULATED_CASES])
def test_a_broken_fault_is_refused(listeners, tmp_path, capsys, what, key, tail) -> None:
    tables = base(listeners)
    tables.pop("stand.links")
    path = tmp_path / "broken.toml"
    path.write_text(emit(tables, tail))
    code = main(["run", str(path), "--out", str(tmp_path)])
    refused(path, key, capsys.readouterr().err, code)
    assert not list(tmp_path.glob("*.tdms"))  # no stand was assembled


def test_every_problem_is_named_at_once(listeners, tmp_path, capsys) -> None:
    path = tmp_path / "many.toml"
    path.write_text(build(listeners, [("profile", "amplitude", "nan"),
                                      ("safety", "temperature_abort", "1000.0"),
                                      ("stand.galil", "gians", '"KP 1"')]))
    assert main(["run", str(path), "--speed", "1"]) == 2
    err = capsys.readouterr().err
    for key in ("profile.amplitude", "safety.temperature_abort", "stand.galil.gians"):
        assert f"{path}: {key}: " in err
    assert "did you mean 'gains'?" in err


def test_not_toml_in_a_subprocess(tmp_path) -> None:
    """The same answer from the installed command, end to end."""
    path = tmp_path / "garbled.toml"
    path.write_text("[profile\nshape = ")
    run = subprocess.run([sys.executable, "-m", "hil.cli", "run", str(path), "--speed", "1"],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 2
    assert f"error: {path}: not valid TOML" in run.stderr
    assert "Traceback" not in run.stderr + run.stdout


def test_a_misspelt_key_in_a_subprocess(listeners, tmp_path) -> None:
    path = tmp_path / "typo.toml"
    path.write_text(build(listeners, [("profile", "amplitde", "0.03")]))
    run = subprocess.run([sys.executable, "-m", "hil.cli", "run", str(path), "--speed", "1"],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 2
    assert f"error: {path}: profile.amplitde: unknown key; did you mean 'amplitude'?" in (
        run.stderr)
    assert "Traceback" not in run.stderr + run.stdout


def test_the_stand_is_frozen_typed_and_round_trips() -> None:
    """The bridge reads the stand by attribute; a campaign makes a new one instead of
    changing the one another run holds; a recording's table reads back the same, and one
    made before a key existed has the shipped stand's value for it."""
    import dataclasses

    from hil.scenario.config import default_stand, embedded_stand, load_scenario
    from hil.scenario.stand import StandConfig

    sc = load_scenario("demo")
    stand = sc.stand
    assert stand.axes.of("faulty") == "B" and stand.coupling_outputs.of("nominal") == 1
    assert stand.galil.torque_limit.test + stand.galil.torque_limit.load <= 6.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        stand.galil.data_record_samples = 8  # type: ignore[misc]
    other = stand.with_environment("realistic")
    assert other.links.environment == "realistic" and stand.links.environment == "clean"
    assert StandConfig.from_dict(stand.as_dict()) == stand
    old = embedded_stand()
    del old["scales"]["load_friction"], old["recording"]
    assert StandConfig.from_dict(old, base=embedded_stand()) == default_stand()
    with pytest.raises(AttributeError):
        stand.scales.counts_per_meter  # noqa: B018 - the misspelling is the test


def test_a_run_to_failure_runs_inside_the_100_percent_duty_region() -> None:
    """The paper's Fig. 10: the shipped runs to failure are inside the actuators' 100 % duty
    region, so only the jam fails the motor; a run to failure that would overheat a healthy
    winding, or that the motor cannot follow on the 28 V bus, is refused before anything
    moves. A 30 s diagnostic run is not held to it."""
    from hil.scenario.config import ConfigError, default_stand, load_scenario, scenario_from_dict
    from hil.stand.envelope import operating_point

    rating = default_stand().actuator
    for name in ("rtf_p40lb", "rtf_p50lb", "rtf_m50lb", "demo"):
        op = operating_point(load_scenario(name).profile, rating)
        assert op.inside and op.rms_current < 0.7 * rating.continuous_current, (name, op)
    base = {"name": "x", "safety": {"failure_is_end": True, "temperature_abort": 95.0},
            "fault": [{"kind": "jam", "actuator": "faulty", "onset": 0.0}]}
    hot = {**base, "profile": {"shape": "sine", "amplitude": 0.04, "frequency": 0.25,
                               "motion": 0.0, "load": 311.0, "duration": 3600.0}}
    with pytest.raises(ConfigError, match=r"100 % duty region.*RMS current of 1\.4"):
        scenario_from_dict(hot)
    fast = {**base, "profile": {"shape": "sine", "amplitude": 0.04, "frequency": 0.6,
                                "motion": 30.0, "cooldown": 15.0, "load": 100.0,
                                "duration": 3600.0}}
    with pytest.raises(ConfigError, match="V more than the bus gives"):
        scenario_from_dict(fast)
    short = {k: v for k, v in hot.items() if k != "safety"}
    short["profile"] = {**hot["profile"], "duration": 30.0}
    assert scenario_from_dict(short).profile.load == 311.0
