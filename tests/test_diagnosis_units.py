"""Diagnosis building blocks on hand-made inputs: the tree, pruning, Z-tests, frames."""

from __future__ import annotations

import numpy as np
import pytest

from drivers.streams import SampleBlock
from reasoning.diagnosis.frames import FrameBuilder, Frames, Signal, Wiring
from reasoning.diagnosis.residuals import Window
from reasoning.diagnosis.signatures import SignatureTable
from reasoning.diagnosis.tree import (
    FeatureTable,
    best_feature,
    build_tree,
    eager_isolate,
    lazy_isolate,
)
from reasoning.diagnosis.ztest import DetectionSettings, SymbolGenerator

#: A Table 4-style example: eight faults, two four-level features.
TABLE4 = {
    "feature": {
        "vibration": {"levels": ["zero", "low", "nominal", "high"], "default": "nominal"},
        "current_ripple": {"levels": ["low", "nominal", "high"], "default": "nominal"},
    },
    "fault": {
        "f1": {"vibration": "zero"}, "f2": {"vibration": "low"},
        "f3": {"vibration": "high"}, "f4": {"vibration": "high", "current_ripple": "high"},
        "f5": {"current_ripple": "high"}, "f6": {"current_ripple": "low"},
        "f7": {}, "f8": {"vibration": "low", "current_ripple": "low"},
    },
}


def test_tree_splits_the_table4_example_in_balanced_parts():
    ft = FeatureTable.from_dict(TABLE4)
    group = [f"f{k}" for k in range(1, 9)]
    # vibration splits 8 into 1/2/3/2 (largest 3); current ripple into 2/4/2 (largest 4)
    assert best_feature(group, list(ft.features), ft) == "vibration"
    tree = build_tree(group, ft)
    assert tree.feature == "vibration"
    sizes = {level: len(child.group) for level, child in tree.children.items()}
    assert sizes == {"zero": 1, "low": 2, "high": 2, "nominal": 3}
    # every leaf is then split by the remaining feature into singletons
    assert sorted(len(leaf) for leaf in tree.leaves()) == [1] * 8
    assert tree.children["nominal"].feature == "current_ripple"


def test_lazy_mode_computes_only_the_features_the_group_needs():
    ft = FeatureTable.from_dict(TABLE4)
    asked = []

    def evaluate(feature):
        asked.append(feature)
        return {"vibration": "high", "current_ripple": "high"}[feature]

    group, path = lazy_isolate(["f3", "f4", "f5"], ft, evaluate)
    assert group == ["f4"]
    assert sorted(path) == [("current_ripple", "high"), ("vibration", "high")]  # a 2|1 tie
    asked.clear()
    group, _ = lazy_isolate(["f1", "f7"], ft, evaluate)  # only vibration splits them
    assert asked == ["vibration"] and group == ["f1", "f7"]  # and "high" fits neither


def test_eager_mode_computes_every_feature_first_and_ends_where_lazy_mode_does():
    """Eager: the whole tree, every feature it uses computed before the walk; the walk ends
    in the same group as lazy mode's, for every combination of levels and with a feature
    the data cannot give."""
    ft = FeatureTable.from_dict(TABLE4)
    group = [f"f{k}" for k in range(1, 9)]
    for vib in ("zero", "low", "nominal", "high", None):
        for ripple in ("low", "nominal", "high", None):
            levels = {"vibration": vib, "current_ripple": ripple}
            asked = []

            def evaluate(feature, levels=levels, asked=asked):
                asked.append(feature)
                return levels[feature]

            eager, _ = eager_isolate(list(group), ft, evaluate)
            assert sorted(set(asked)) == ["current_ripple", "vibration"]  # both, up front
            assert asked[:2] in (["vibration", "current_ripple"],
                                 ["current_ripple", "vibration"])
            lazy, _ = lazy_isolate(list(group), ft, lambda f, levels=levels: levels[f])
            assert eager == lazy, (levels, eager, lazy)


def test_best_first_search_splits_the_largest_group_first():
    """With a budget of splits, best-first spends them where the most faults are still
    together; depth-first goes down the first part; unbounded, both grow the same tree."""
    ft = FeatureTable.from_dict(TABLE4)
    group = [f"f{k}" for k in range(1, 9)]
    best = build_tree(group, ft, search="best_first", max_splits=2)
    depth = build_tree(group, ft, search="depth_first", max_splits=2)
    assert best.feature == depth.feature == "vibration"
    split = {level for level, child in best.children.items() if child.feature}
    assert split == {"nominal"}  # the part of three, the largest
    first = next(lvl for lvl, child in depth.children.items() if len(child.group) > 1)
    assert first != "nominal"  # the first part that can be split, in the table's order
    assert {level for level, child in depth.children.items() if child.feature} == {first}
    whole = [build_tree(group, ft, search=s) for s in ("best_first", "depth_first")]
    assert sorted(map(tuple, whole[0].leaves())) == sorted(map(tuple, whole[1].leaves()))
    with pytest.raises(ValueError):
        build_tree(group, ft, search="random")


def test_lazy_mode_never_empties_the_set():
    ft = FeatureTable.from_dict(TABLE4)
    group, _ = lazy_isolate(["f1", "f2"], ft, lambda f: "high")  # a level nobody predicts
    assert group == ["f1", "f2"]


def test_shipped_tables_load_and_name_the_same_channels_as_the_models():
    for m in (1, 2):
        table = SignatureTable.shipped(m)
        assert table.model == m and table.faults
    t1 = SignatureTable.shipped(1)
    from hil.campaigns.diagnosis import MIX

    # the Table 5 fault kinds, and the dead sensors' classes beside the stuck ones
    assert set(t1.faults) == set(MIX[1]) - {"nominal"} | {"current_sensor_failure",
                                                          "temperature_sensor_failure"}
    assert "current_sensor_bias" in t1.faults and t1.faults["current_sensor_bias"].label.startswith(
        "motor current")
    FeatureTable.shipped()


def test_pruning_follows_symbols_delays_and_stuck_markers():
    t = SignatureTable.shipped(1)
    all_faults = list(t.faults)
    # a friction rise only: jam, spall and the current-scaling fault explain it
    kept = t.prune(all_faults, 11.0, 10.0, {"current_friction": "+"}, {}, set())
    assert {"jam", "spall", "current_sensor_scaling"} <= set(kept)
    assert "current_sensor_bias" not in kept and "position_sensor_failure" in kept
    # the stuck-position requirement prunes the position fault once its delay has passed
    kept = t.prune(all_faults, 14.0, 10.0, {"current_friction": "+"}, {}, set())
    assert "position_sensor_failure" not in kept
    # a frozen position reading leaves only what may freeze it
    kept = t.prune(all_faults, 11.0, 10.0, {"current_shape": "X"}, {}, {"position"})
    assert set(kept) == {"position_sensor_failure", "motor_failure"}
    # bias versus drift by the slope of the offset
    pairs = (("0", "current_sensor_bias", "current_sensor_drift"),
             ("-", "current_sensor_drift", "current_sensor_bias"))
    for slope, fault, other in pairs:
        kept = t.prune(all_faults, 20.0, 10.0, {"current_offset": "-"},
                       {"current_offset": slope}, set())
        assert fault in kept and other not in kept


def test_malformed_signature_table_is_refused_with_its_name():
    with pytest.raises(ValueError, match="unknown symbol"):
        SignatureTable.from_dict({"model": 1, "channels": ["a"], "delay": {"a": 1},
                                  "fault": [{"name": "f", "a": "++"}]}, "bad.toml")
    with pytest.raises(ValueError, match=r"bad\.toml"):
        SignatureTable.from_dict({"model": 1}, "bad.toml")


def _window(t1, value, flat=False):
    return Window(t1, {"temperature": value}, {"temperature": flat}, True)


def test_z_test_needs_persistence_and_gives_sign_and_slope():
    gen = SymbolGenerator(("temperature",), {"temperature": 0.1}, {"temperature": 0.01},
                          DetectionSettings(z=5, persist=2, slope_window=3.0))
    assert gen.feed(_window(1.0, 0.0)) == []
    assert gen.feed(_window(1.5, 0.8)) == []  # one window over: not yet
    assert gen.feed(_window(2.0, 0.9)) == [("detection", ("temperature", "+"))]
    news = []
    for k in range(20):  # a drift: the statistic keeps rising
        news += gen.feed(_window(2.5 + 0.5 * k, 1.0 + 0.1 * k))
    kinds = [kind for kind, _ in news]
    assert kinds == ["symbol", "slope"]
    sym = news[0][1]
    # judged only on windows wholly after the detection (a 1 s window: from t = 3 s on)
    assert sym.magnitude == "+" and sym.t >= 3.0 and sym.slope == "+"


def test_a_huge_deviation_is_confirmed_by_one_window():
    gen = SymbolGenerator(("temperature",), {"temperature": 0.1}, {})
    assert gen.feed(_window(1.0, 50.0)) == [("detection", ("temperature", "+"))]


def test_stuck_marker_from_a_frozen_reading():
    gen = SymbolGenerator(("temperature",), {"temperature": 0.1}, {})
    news = gen.feed(_window(1.0, 0.0, flat=True))
    assert ("stuck", "temperature") in news


def test_frame_builder_bins_dense_streams_and_waits_for_slow_ones():
    w = Wiring(position=Signal("a", "x"), current=Signal("a", "i"), load=Signal("b", "f"),
               temperature=Signal("b", "T"), command=Signal("a", "x"), accel=Signal("c", "g"),
               load_current=None, load_position=None)
    fb = FrameBuilder(w)
    t_a = np.arange(0, 2.0, 1 / 128)
    fb.add(SampleBlock("a", 0.0, None, ("x", "i"), ("m", "A"),
                       np.column_stack([t_a, np.ones_like(t_a)]), t_a))
    assert len(fb.take()) == 0  # stream b has not arrived
    fb.add(SampleBlock("b", 0.0, 1000.0, ("f", "T"), ("N", "C"),
                       np.column_stack([np.full(1500, 3.0), np.arange(1500) / 1000.0])))
    fr = fb.take()
    assert 140 <= len(fr) <= 150  # up to 1.5 s, the slower stream's reach
    assert np.allclose(fr["load"], 3.0)
    assert np.allclose(fr["temperature"], fr.t, atol=1e-3)  # bin means at the bin centres
    assert np.allclose(fr["position"], fr.t, atol=1e-3)  # interpolated sparse stream
    assert np.isnan(fr["load_current"]).all()  # not wired: a gap, and frames do not wait
    assert np.isnan(fr["load_position"]).all()


def test_a_dense_timestamped_record_is_averaged_not_sampled_at_one_phase():
    """A 512 Hz data record (timestamped, as the Galil's are) whose current carries a ripple
    locked to the 100 Hz setpoints: its frames are the bin averages, the mean current, not
    the ripple's value at the bin centre; a 128 Hz record is still interpolated."""
    w = Wiring(position=Signal("dr", "x"), current=Signal("dr", "i"), load=Signal("dr", "x"),
               temperature=Signal("dr", "x"), command=Signal("dr", "x"), accel=Signal("c", "g"),
               load_current=Signal("dr", "i"), load_position=Signal("dr", "x"))
    for rate, mean in ((512.0, True), (128.0, False)):
        t = np.arange(0, 2.0, 1 / rate)
        ripple = 2.0 + 0.15 * np.cos(2 * np.pi * 100.0 * t)  # at every bin centre: 1.85
        fb = FrameBuilder(w)
        fb.add(SampleBlock("dr", 0.0, None, ("x", "i"), ("m", "A"),
                           np.column_stack([t, ripple]), t))
        fr = fb.take()
        assert len(fr) > 150
        assert fb._mean["current"] is mean
        if mean:
            assert np.allclose(fr["current"], 2.0, atol=0.04)
            centres = np.interp(fr.t, t, ripple)  # what interpolation gave
            assert np.all(centres < 1.9)  # 0.1 A and more low, on every frame


def test_frames_do_not_depend_on_how_the_blocks_were_cut():
    """A 128 Hz data record (one or two records a bin) and a 1 kHz card with a sample on
    every bin edge, cut as a live loop delivers them (10 ms) and as a recording is read
    back (joined per stream): the frames must be the same."""
    from drivers.streams import coalesce

    rng = np.random.default_rng(3)
    w = Wiring(position=Signal("dr", "x"), current=Signal("dr", "i"), load=Signal("low", "f"),
               temperature=Signal("low", "T"), command=Signal("sp", "c"),
               accel=Signal("high", "g"), load_current=Signal("dr", "i"),
               load_position=Signal("dr", "x"))
    blocks = []
    for k in range(300):  # 3 s of 10 ms loop cycles
        t0 = k * 0.01
        first, end = (int(np.ceil(t * 128 - 1e-9)) for t in (t0, t0 + 0.01))  # records in it
        blocks.append(SampleBlock("dr", first / 128, 128.0, ("x", "i"), ("m", "A"),
                                  rng.normal(size=(end - first, 2))))
        blocks.append(SampleBlock("low", t0, 1000.0, ("f", "T"), ("N", "C"),
                                  rng.normal(size=(10, 2))))
        blocks.append(SampleBlock("sp", t0, None, ("c",), ("m",), rng.normal(size=(1, 1)),
                                  np.array([t0])))
    frames = []
    for feed in (blocks, coalesce(blocks, 0.5), coalesce(blocks, 2.0)):
        fb = FrameBuilder(w)
        parts = []
        for b in feed:
            if b.n_samples:
                fb.add(b)
                parts.append(fb.take())
        frames.append(Frames.join(parts))
    n = min(len(f) for f in frames)
    assert n > 250
    for f in frames[1:]:
        assert np.array_equal(f.t[:n], frames[0].t[:n])
        for c in ("position", "current", "load", "temperature", "command"):
            assert np.allclose(f[c][:n], frames[0][c][:n], rtol=0, atol=1e-9), c


def test_a_fault_the_feature_says_nothing_about_stays_in_every_part():
    ft = FeatureTable.from_dict({
        "feature": {"vibration": {"levels": ["zero", "nominal", "high"], "default": "nominal"}},
        "fault": {"spall": {"vibration": "high"}, "motor": {"vibration": "?"}}})
    group, path = lazy_isolate(["spall", "motor", "bias"], ft, lambda f: "high")
    assert path == [("vibration", "high")] and group == ["spall", "motor"]
    group, _ = lazy_isolate(["spall", "motor", "bias"], ft, lambda f: "zero")
    assert group == ["motor"]  # nobody predicts zero but the unconstrained one


def test_rtf_load_with_a_minus_sign_parses_as_the_paper_writes_it():
    from hil.cli import _join_load, build_parser

    args = build_parser().parse_args(_join_load(["run", "rtf", "--load", "-50lb", "--seed", "3"]))
    assert args.load == "-50lb" and args.seed == 3


def test_a_sign_flip_is_not_persistence():
    """Two windows over the threshold on opposite sides are two different deviations."""
    gen = SymbolGenerator(("temperature",), {"temperature": 0.1}, {},
                          DetectionSettings(z=5, persist=2))
    assert gen.feed(_window(1.0, -0.8)) == []
    assert gen.feed(_window(1.5, 0.8)) == []
    assert gen.feed(_window(2.0, 0.9)) == [("detection", ("temperature", "+"))]


def test_the_last_window_of_a_run_cut_short_confirms_on_its_own():
    """A supervisor trip ends the data: the last window is all the evidence there is."""
    gen = SymbolGenerator(("temperature",), {"temperature": 0.1}, {},
                          DetectionSettings(z=5, persist=2))
    assert gen.feed(_window(1.0, 0.0)) == []
    assert gen.feed(_window(1.5, 0.8), last=True) == [("detection", ("temperature", "+"))]


def test_the_current_split_needs_motion_each_way_not_a_share_of_the_window():
    """A window moving 0.5 s one way, at rest, then 3 s the other way gets its
    offset/friction split (a failed motor back-driven under a trapezoid's dwells looks like
    this); one that moved only 0.2 s one way does not. The frames at rest, where the motor
    holds its load anywhere inside the stiction band, take no part in the split."""
    from reasoning.diagnosis.models import NominalModel
    from reasoning.diagnosis.residuals import ResidualGenerator

    rg = ResidualGenerator(NominalModel(), 1, 0.01)
    t = np.arange(400) * 0.01
    for up, split in ((50, True), (20, False)):
        sgn = np.zeros(400)
        sgn[:up] = 1.0
        sgn[100:] = -1.0  # 1 s at rest, then 3 s the other way
        r = np.where(sgn == 0, 1.5, 0.3 + 0.1 * sgn)  # at rest: held in the stiction band
        w = {"t": t, "r_current": r, "sgn": sgn, "heading": sgn, "load": np.zeros(400),
             "position": t, "current": r, "temperature": np.full(400, 30.0), "command": t,
             "r_temperature": np.zeros(400)}
        values = rg._window(4.0, w).values
        if split:
            assert values["current_offset"] == pytest.approx(0.3)
            assert values["current_friction"] == pytest.approx(0.1)
            assert values["current_shape"] == pytest.approx(0.0, abs=1e-12)
        else:
            assert np.isnan(values["current_offset"]) and np.isnan(values["current_shape"])


def test_a_nut_that_stalls_while_commanded_to_move_keeps_its_current_residual():
    """A failed motor under a light load: the nut does not move, the servo sits at the current
    limit while the command goes on. The frames count by the command's heading, so the
    window has an offset (there is no friction to see: the nut never moves)."""
    from reasoning.diagnosis.models import NominalModel
    from reasoning.diagnosis.residuals import ResidualGenerator, heading

    v = np.zeros(400)
    v_cmd = 0.03 * np.sin(2 * np.pi * 0.25 * np.arange(400) * 0.01)
    way = heading(v, v_cmd)
    assert (way > 0).sum() > 100 and (way < 0).sum() > 100
    assert np.array_equal(heading(v_cmd, np.zeros(400)), way)  # else the nut's own heading
    rg = ResidualGenerator(NominalModel(), 1, 0.01)
    t = np.arange(400) * 0.01
    r = np.full(400, 9.8)
    w = {"t": t, "r_current": r, "sgn": np.zeros(400), "heading": way, "load": np.zeros(400),
         "position": np.zeros(400), "current": r, "temperature": np.full(400, 30.0),
         "command": v_cmd, "r_temperature": np.zeros(400)}
    assert rg._window(4.0, w).values["current_offset"] == pytest.approx(9.8)


def test_the_offset_spread_grows_with_the_load_and_the_fit_recovers_it():
    """The current offset's nominal spread is a part at no load and a part proportional to
    the load: fitted back from windows drawn that way, and a 0.03 A offset is a deviation
    at no load but not at 300 N."""
    from reasoning.diagnosis.fit import load_spread
    from reasoning.diagnosis.ztest import SymbolGenerator

    rng = np.random.default_rng(3)
    load = rng.choice([0.0, 150.0, 300.0], 6000)
    deviation = rng.standard_normal(6000) * np.hypot(0.004, 1e-4 * load)
    sigma, per_newton = load_spread(deviation, load)
    assert sigma == pytest.approx(0.004, rel=0.08)
    assert per_newton == pytest.approx(1e-4, rel=0.08)
    gen = SymbolGenerator(("current_offset",), {"current_offset": sigma}, {},
                          per_newton={"current_offset": per_newton})
    assert gen.z_score("current_offset", 0.03, 0.0) > 5.0
    assert abs(gen.z_score("current_offset", 0.03, 300.0)) < 1.5


def test_the_nominal_model_is_fitted_as_an_estimator() -> None:
    """Settings in the constructor and kept as given; ``fit`` returns the estimator, what it
    learnt in attributes ending in ``_``; the saved model loads as the diagnoser's."""
    import tempfile
    from pathlib import Path

    from hil.campaigns.diagnosis import Spec, run_scenario
    from reasoning.diagnosis.fit import NominalModelEstimator
    from reasoning.diagnosis.models import NominalModel
    from reasoning.diagnosis.ztest import DetectionSettings

    runs = [run_scenario(Spec(k, "nominal", shape, load, 0.04, 0.0, 3 + k, None,
                              duration=10.0), None, True)["run"]
            for k, (shape, load) in enumerate((("sine", 35.0), ("triangle", -35.0)))]
    settings = DetectionSettings(slope_window=4.0)
    estimator = NominalModelEstimator(settings, settle=0.5)
    assert not hasattr(estimator, "model_")  # nothing is learnt before fit
    assert estimator.fit(runs, groups=["lab", "lab"], source=["a", "b"]) is estimator
    assert estimator.settings is settings and estimator.settle == 0.5
    assert len(estimator.current_) == 7 and estimator.current_ == estimator.model_.current
    assert "m1.current_offset" in estimator.sigma_ and estimator.slope_sigma_
    assert estimator.thermal_ is estimator.model_.thermal
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "model.json"
        estimator.save(path)
        loaded = NominalModel.load(path)
    assert loaded.current == estimator.current_ and loaded.source == ["a", "b"]
    assert len(estimator.load_force_) == 7 and loaded.load_force == estimator.load_force_
    with pytest.raises(ValueError, match="2 group labels for 1 runs"):
        NominalModelEstimator().fit(runs[:1], groups=["lab", "lab"])


def test_eq6_load_comes_back_from_the_load_actuators_current_and_travel() -> None:
    """Eq. 6's load model fitted on frames whose cell reads a known mix of the load motor's
    current (two gains, by who drives), the load side's inertia, friction and the coupling's
    mass: the fit gives the gains back; a model without it is refused by Model 2."""
    from reasoning.diagnosis.models import NominalModel, fit_load_force, kinematics
    from reasoning.diagnosis.residuals import ResidualGenerator

    dt, rng = 0.01, np.random.default_rng(5)
    t = np.arange(0.0, 30.0, dt)
    x = 0.04 * np.sin(2 * np.pi * 0.3 * t) + 0.01 * np.sin(2 * np.pi * 1.1 * t)
    y = -x + 1e-5 * np.sin(2 * np.pi * 9.0 * t)  # facing the test nut, through a spring
    i_load = 0.4 * np.sin(2 * np.pi * 0.17 * t) + 0.05 * rng.standard_normal(t.size)
    vy, ay = kinematics(y, dt)
    _, ax = kinematics(x, dt)
    gains = np.where(i_load * vy >= 0, 350.0, 280.0)
    cell = gains * i_load - 100.0 * ay - 190.0 * vy - 12.0 * np.tanh(vy / 2e-3) + 0.5 - 50.0 * ax
    frames = Frames(t, {"position": x, "load": cell + 0.5 * rng.standard_normal(t.size),
                        "load_current": i_load, "load_position": y})
    g = fit_load_force([frames], dt)
    assert g[:2] == pytest.approx([350.0, 280.0], rel=0.02)
    assert g[2] == pytest.approx(-100.0, rel=0.1) and g[6] == pytest.approx(-50.0, rel=0.1)
    assert np.isnan(frames["current"]).all()  # a column not given is a gap
    with pytest.raises(ValueError, match=r"eq\. 6"):
        ResidualGenerator(NominalModel(), 2)
