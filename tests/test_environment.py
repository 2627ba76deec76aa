"""A stand as untidy as a real one: the realistic environment adds mains pickup, switching
and spikes on the analog lines, structure-borne vibration at the accelerometers, the room's
temperature cycle, acceleration loads and free play on the load path — and the clean stand
(the default) has none of it."""

from __future__ import annotations

import numpy as np
import pytest
from rig import Rig

from drivers.ni6259 import AcquisitionType, TerminalConfiguration
from emulators.plant import Stand, load_parameters
from emulators.plant.parameters import EnvironmentParameters, load_environment


def _load_cell_at_rest(environment: str | None, seconds: float = 2.0) -> np.ndarray:
    """The load cell's volts on Dev1 at 1 kHz while nothing moves: noise and pickup only."""
    rig = Rig(environment=environment)
    try:
        task = rig.daq.task("low")
        task.ai_channels.add_ai_voltage_chan("Dev1/ai0", "load_cell",
                                             TerminalConfiguration.DIFF, -10.0, 10.0)
        task.timing.cfg_samp_clk_timing(1000.0, sample_mode=AcquisitionType.CONTINUOUS,
                                        samps_per_chan=10000)
        task.start()
        parts = []
        for k in range(1, round(seconds * 10) + 1):
            rig.clock.sleep_until(0.1 * k)
            parts.append(task.read_block(timeout=0.0).column("load_cell"))
        task.close()
        return np.concatenate(parts)
    finally:
        rig.close()


def _line(volts: np.ndarray, hz: float, rate: float = 1000.0) -> float:
    """Amplitude of the ``hz`` line in ``volts`` (a whole number of its periods)."""
    n = volts.size
    t = np.arange(n) / rate
    return 2.0 * abs(np.mean((volts - volts.mean()) * np.exp(-2j * np.pi * hz * t)))


def test_the_clean_stand_has_no_environment_and_the_preset_loads() -> None:
    assert load_environment(None).clean and load_environment("clean").clean
    assert Stand(load_parameters(seed=4), seed=4).params.environment == EnvironmentParameters()
    real = load_environment("realistic")
    assert not real.clean
    assert real.mains_hz == 60.0 and real.ambient_swing > 0 and real.backlash > 0
    assert real.structure_tone_hz and real.load_disturbance_hz


def test_an_unknown_environment_key_is_named(tmp_path) -> None:
    path = tmp_path / "env.toml"
    path.write_text("[environment]\nmains = 1e-3\nmians_hz = 50.0\n")
    with pytest.raises(ValueError, match="mians_hz"):
        load_environment(path)


def test_mains_pickup_reaches_the_card_only_in_the_realistic_environment() -> None:
    clean, real = _load_cell_at_rest(None), _load_cell_at_rest("realistic")
    env = load_environment("realistic")
    # the 60 Hz line and its third harmonic at the preset's amplitudes (one code of ±10 V is
    # 0.3 mV, the cell's own noise 10 mV rms, so the lines are found by correlation)
    assert _line(real, 60.0) == pytest.approx(env.mains, rel=0.4)
    assert _line(clean, 60.0) < 0.4 * env.mains
    # nothing on the clean stand is ten times the cell's own noise, as a spike is
    assert np.sum(np.abs(clean - np.median(clean)) > 0.5 * env.spike) == 0


def test_the_pickup_has_the_mains_its_harmonic_and_the_aliased_switching() -> None:
    """Noise-free, each source at its amplitude: the third harmonic, and the 16 kHz
    switching where a 20 kHz scan clock puts its alias (4 kHz)."""
    from emulators.plant.interference import Pickup

    env = load_environment("realistic")
    quiet = EnvironmentParameters(**{**env.__dict__, "spike": 0.0})
    rate = 20000.0
    volts = Pickup(quiet, np.random.default_rng(0)).volts(np.arange(20000) / rate, rate)
    assert _line(volts, 60.0, rate) == pytest.approx(env.mains, rel=1e-3)
    assert _line(volts, 180.0, rate) == pytest.approx(env.mains_harmonic, rel=1e-3)
    assert _line(volts, 4000.0, rate) == pytest.approx(env.switching, rel=1e-3)
    assert Pickup(EnvironmentParameters(), np.random.default_rng(0)).volts(
        np.arange(10) / rate, rate).size == 0
    # spikes: single samples of the preset's height, at its rate (Poisson over 2000 s)
    spiky = EnvironmentParameters(spike=env.spike, spike_rate=env.spike_rate)
    t = np.arange(2_000_000) / 1000.0
    hits = np.abs(Pickup(spiky, np.random.default_rng(1)).volts(t, 1000.0)) == env.spike
    assert hits.sum() == pytest.approx(env.spike_rate * 2000, rel=0.3)


def test_the_room_cycles_and_the_load_path_is_shaken() -> None:
    """In the compiled physics: the ambient follows the room's cycle, and the coupling's
    force carries the acceleration-load tones and goes slack inside the free play."""
    from emulators.galil import LocalLink
    from emulators.stand import EmulatedStand

    for environment in (None, "realistic"):
        stand = EmulatedStand(5, [], galil=None, cards=False, environment=environment)
        try:
            plant, ctl = stand.plant, stand.controller
            link = LocalLink(ctl)
            for line in ("KPA=0;KDA=0;KIA=0;KPB=0;KDB=0;KIB=0;KPC=0;KDC=0;KIC=0", "SH",
                         "CB 1;SB 2"):  # the load coupled to the faulty actuator, all at rest
                assert not link.command(line).endswith(b"?"), line
            forces = []
            for k in range(1, 301):
                ctl.advance_to(0.01 * k)
                forces.append(plant.force)
            env = plant.params.environment
            ambient = float(plant.actuators[0]._state["ambient"])
            if environment is None:
                assert np.ptp(forces) == 0.0
                assert ambient == plant.params.ambient_temperature
            else:
                # at rest the tones alone move the coupling (within the three amplitudes)
                assert 0.0 < np.ptp(forces) <= 6 * env.load_disturbance
                assert ambient != plant.params.ambient_temperature
        finally:
            stand.close()


def test_hil_run_in_the_realistic_environment_end_to_end(tmp_path) -> None:
    """``hil run sine_60s --environment realistic``: the healthy stand, shaken and humming,
    runs its profile, and the diagnoser judged against the realistic stand's own nominal
    model raises no alarm; a bad environment is refused before anything moves."""
    import json
    import subprocess
    import sys

    answer = tmp_path / "r.json"
    run = subprocess.run([sys.executable, "-m", "hil.cli", "run", "sine_60s", "--environment",
                          "realistic", "--out", str(tmp_path), "--json", str(answer)],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout + run.stderr
    out = json.loads(answer.read_text())
    assert out["result"]["end"] == "complete", out["result"]
    assert out["diagnosis"]["detected_at"] is None, out["diagnosis"]
    # offline, the recording's own stand names its environment, and so its nominal model
    recordings = list(tmp_path.glob("*.tdms"))
    assert len(recordings) == 1
    offline = subprocess.run([sys.executable, "-m", "hil.cli", "diagnose", str(recordings[0]),
                              "--json", str(tmp_path / "d.json")], capture_output=True,
                             text=True, timeout=300)
    assert offline.returncode == 0, offline.stdout + offline.stderr
    assert json.loads((tmp_path / "d.json").read_text())["diagnosis"]["detected_at"] is None
    bad = tmp_path / "env.toml"
    bad.write_text("[environment]\nmains_volts = 1e-3\n")
    refused = subprocess.run([sys.executable, "-m", "hil.cli", "run", "sine_60s",
                              "--environment", str(bad), "--out", str(tmp_path / "no")],
                             capture_output=True, text=True, timeout=120)
    assert refused.returncode == 2, refused.stdout + refused.stderr
    assert "mains_volts" in refused.stderr and "Traceback" not in refused.stderr
    assert not (tmp_path / "no").exists() or not list((tmp_path / "no").glob("*.tdms"))


def test_the_galil_current_monitors_pick_up_the_lines_too() -> None:
    """The current monitors reach the Galil's analog inputs over a cable of their own: in the
    realistic environment they carry the mains (sampled at the servo's 1024 Hz) with phases
    of their own, and a stuck current sensor, injected after the line, stays still."""
    from emulators.plant.stand import CURRENT_MONITOR, SERVO_RATE
    from emulators.stand import EmulatedStand

    env = load_environment("realistic")
    n = int(SERVO_RATE * 20)  # 20 s, a whole number of 60 Hz periods at 1024 Hz: 1200
    times = np.arange(n) / SERVO_RATE
    lines = {}
    for environment in (None, "realistic"):
        stand = EmulatedStand(5, [], galil=None, cards=False, environment=environment)
        try:
            volts = stand.plant.monitor_volts(np.zeros((n, 3)), times)
        finally:
            stand.close()
        lines[environment] = [_line(volts[:, k], 60.0, SERVO_RATE) for k in range(3)]
        spikes = np.sum(np.abs(volts) > 0.5 * env.spike * CURRENT_MONITOR)
        assert (spikes > 0) == (environment == "realistic")
    assert lines["realistic"] == pytest.approx([env.mains] * 3, rel=0.4)
    assert max(lines[None]) < 0.4 * env.mains
    stuck = EmulatedStand(5, [{"kind": "stuck", "sensor": "current_faulty", "onset": 1.0}],
                          galil=None, cards=False, environment="realistic")
    try:
        held = stuck.plant.monitor_volts(np.zeros((n, 3)), times)[times >= 1.0, 1]
    finally:
        stuck.close()
    assert np.ptp(held) == 0.0
