"""Stand physics: each fault does what it should, and only that."""

from __future__ import annotations

import numpy as np
import pytest
from rig import Rig

from drivers.ni6259 import AcquisitionType, TerminalConfiguration, ThermocoupleType


def run(faults: list[dict] | None, seconds: float, load_volts: float = 0.6, seed: int = 3):
    """Sine on the faulty actuator under load; returns the rig after ``seconds``."""
    rig = Rig(faults, seed=seed)
    rig.servo()
    rig.command(f"SB 2;OFC={load_volts}")
    currents = []
    for k in range(1, int(seconds * 100) + 1):
        t = k / 100
        rig.sine("B", t)
        rig.clock.sleep_until(t)
        currents.append(rig.stand.faulty.current)
    rig.currents = np.array(currents)
    return rig


def test_jam_raises_current_and_temperature() -> None:
    healthy = run(None, 40.0)
    jammed = run([{"kind": "jam", "actuator": "faulty", "onset": 0.0, "magnitude": 1.0}], 40.0)
    try:
        rms = [np.sqrt(np.mean(r.currents[1000:] ** 2)) for r in (healthy, jammed)]
        assert rms[1] > 1.5 * rms[0]
        wh, hh, nh = healthy.stand.temperatures("faulty")
        wj, hj, nj = jammed.stand.temperatures("faulty")
        assert wj > wh + 2 and hj > hh and nj > nh + 0.5
        assert wj > hj  # the housing lags the winding
    finally:
        healthy.close()
        jammed.close()


def vibration_energy(rig: Rig, role: str) -> float:
    t = rig.stand.t
    times = np.arange(t - 1.0, t, 1 / 20000)
    return float(np.mean(rig.stand.sample(f"accel_{role}", times) ** 2))


def test_spall_raises_vibration_energy() -> None:
    healthy = run(None, 6.0)
    spalled = run([{"kind": "spall", "actuator": "faulty", "onset": 1.0, "magnitude": 1.0}], 6.0)
    try:
        assert vibration_energy(spalled, "faulty") > 3 * vibration_energy(healthy, "faulty")
        # the nominal actuator's nut is untouched by the faulty one's spall
        assert vibration_energy(spalled, "nominal") == pytest.approx(
            vibration_energy(healthy, "nominal"), rel=0.2)
    finally:
        healthy.close()
        spalled.close()


def test_a_jam_quiets_the_nut() -> None:
    """The jammed balls skid: a jam's vibration energy is low (the paper's Table 4), a spall's high.

    Over the jam magnitudes of the diagnosis campaigns (0.1–0.3) and the run to failure's (1),
    the nut's energy stays between a fifth of a healthy one's and 0.6 of it, never zero: the
    skidding balls still rub.
    """
    healthy = run(None, 6.0)
    try:
        reference = vibration_energy(healthy, "faulty")
        nominal = vibration_energy(healthy, "nominal")
    finally:
        healthy.close()
    ratios = []
    for magnitude in (0.1, 0.3, 1.0):
        jammed = run([{"kind": "jam", "actuator": "faulty", "onset": 1.0,
                       "magnitude": magnitude}], 6.0)
        try:
            ratios.append(vibration_energy(jammed, "faulty") / reference)
            # the other actuator's nut is untouched by this one's jam
            assert vibration_energy(jammed, "nominal") == pytest.approx(nominal, rel=0.2)
        finally:
            jammed.close()
    assert 0.2 < ratios[2] < ratios[1] < ratios[0] < 0.6


def test_motor_failure_removes_torque() -> None:
    rig = run([{"kind": "motor_failure", "actuator": "faulty", "onset": 2.0}], 4.0)
    try:
        assert rig.stand.faulty.motor_failed
        assert rig.stand.faulty.torque == 0.0
        assert abs(rig.stand.faulty.current) > 0.5  # the amplifier still drives the sink
        assert abs(int(rig.link.command("TEB")[:-3])) > 5000  # the axis no longer follows
    finally:
        rig.close()


def read_everything(faults: list[dict] | None) -> dict[str, np.ndarray]:
    rig = Rig(faults, seed=5)
    try:
        rig.servo()
        rig.command("SB 2;OFC=0.5")
        low = rig.daq.task("low")
        low.ai_channels.add_ai_voltage_chan("Dev1/ai0", "load_cell", TerminalConfiguration.DIFF,
                                            -10.0, 10.0)
        for k, name in enumerate(["tc_nut_nominal", "tc_housing_nominal", "tc_nut_faulty",
                                  "tc_housing_faulty"], start=1):
            low.ai_channels.add_ai_thrmcpl_chan(f"Dev1/ai{k}", name, 0, 200,
                                                thermocouple_type=ThermocoupleType.T)
        low.timing.cfg_samp_clk_timing(1000.0, sample_mode=AcquisitionType.CONTINUOUS)
        high = rig.daq.task("high")
        high.ai_channels.add_ai_voltage_chan("Dev2/ai0:1", "accel", min_val=-5, max_val=5)
        high.timing.cfg_samp_clk_timing(20000.0, sample_mode=AcquisitionType.CONTINUOUS)
        low.start()
        high.start()
        out: dict[str, list] = {}
        for k in range(1, 301):
            t = k / 100
            rig.sine("B", t)
            rig.clock.sleep_until(t)
            for task in (low, high):
                block = task.read_block(timeout=0)
                for j, name in enumerate(block.channels):
                    out.setdefault(name, []).append(block.data[:, j])
            out.setdefault("encoder_faulty", []).append(np.array([rig.stand.encoder(1)]))
        return {k: np.concatenate(v) for k, v in out.items()}
    finally:
        rig.close()


@pytest.mark.parametrize("fault, sensor", [
    ({"kind": "bias", "sensor": "tc_housing_faulty", "onset": 1.0, "magnitude": 3.0},
     "tc_housing_faulty"),
    ({"kind": "stuck", "sensor": "load_cell", "onset": 1.0}, "load_cell"),
    ({"kind": "scaling", "sensor": "accel_faulty", "onset": 1.0, "magnitude": 0.5}, "accel1"),
])
def test_sensor_fault_changes_only_its_own_channel(fault: dict, sensor: str) -> None:
    clean = read_everything(None)
    faulty = read_everything([fault])
    for name in clean:
        if name == sensor:
            assert not np.array_equal(clean[name], faulty[name])
        else:
            assert np.array_equal(clean[name], faulty[name]), name


def test_sensor_fault_kinds() -> None:
    from emulators.plant import SensorFault

    t = np.array([0.0, 1.0, 2.0, 3.0])
    x = np.array([1.0, 2.0, 3.0, 4.0])
    assert list(SensorFault("bias", "load_cell", 1.0, 10.0).apply_block(t, x)) == [1, 12, 13, 14]
    assert list(SensorFault("drift", "load_cell", 1.0, 1.0).apply_block(t, x)) == [1, 2, 4, 6]
    assert list(SensorFault("scaling", "load_cell", 1.0, 1.0).apply_block(t, x)) == [1, 4, 6, 8]
    assert list(SensorFault("dead", "load_cell", 1.0).apply_block(t, x)) == [1, 0, 0, 0]
    assert list(SensorFault("stuck", "load_cell", 1.0).apply_block(t, x)) == [1, 2, 2, 2]


def test_bad_scenario_entries_are_named() -> None:
    from emulators.plant import FaultSchedule

    with pytest.raises(ValueError, match="fault 2: kind 'melt'"):
        FaultSchedule.from_table([{"kind": "jam"}, {"kind": "melt"}])
    with pytest.raises(ValueError, match="fault 1: sensor"):
        FaultSchedule.from_table([{"kind": "bias", "sensor": "nowhere"}])


def test_shipped_scenarios_load() -> None:
    from emulators.plant.scenarios import load_faults, shipped

    names = shipped()
    assert {"jam_rtf", "spall", "motor_failure", "sensor_faults"} <= set(names)
    for name in names:
        schedule = load_faults(name)
        assert schedule.component or schedule.sensor
    kinds = {f.kind for f in load_faults("sensor_faults").sensor}
    assert kinds == {"bias", "drift", "scaling", "dead", "stuck"}
    with pytest.raises(FileNotFoundError, match="no scenario"):
        load_faults("nope")


def test_a_motor_at_its_bus_limit_draws_a_steady_current() -> None:
    """The load motor driving at a speed whose back-EMF nearly fills the 28 V bus: the bus
    limit is taken at the sample's new speed, so the current settles where the winding's drop
    and the back-EMF meet the bus, and a monitor read on any sample reads the current that
    makes the torque. Taken at the old speed, this winding (Kt²·dt/(J·R) above 1) chattered
    between its limit and the command on alternate samples."""
    from emulators.plant.physics import actuator_step
    from emulators.plant.stand import flea_stand

    stand = flea_stand(seed=1)
    load, record = stand.actuators[2], stand._acts[2:3]
    dt, force = 1e-3, 150.0  # N against the motion
    load.speed = -0.087 / load.metres_per_rad  # the sweep's fastest stroke, rad/s
    currents, speeds = [], []
    for _ in range(400):
        actuator_step(record[0], -1.2, -force, dt)  # the command asks for its whole 1.2 A
        currents.append(load.current)
        speeds.append(load.speed)
    i, w = np.array(currents[200:]), np.array(speeds[200:])
    assert np.all(np.abs(i) < 1.2)  # the bus, not the command, sets the current
    assert np.ptp(i) < 0.02  # steady: no sample-to-sample chatter
    a = record[0]
    drop = np.abs(i) * a["r_hot"] + a["torque_constant"] * np.abs(w)
    assert np.allclose(drop, a["bus"], atol=0.05)  # where the drop and the EMF meet the bus
