"""Attribution (the ANN's parts switched on one by one) and robust ranking (the rig's uncertain
parameters drawn within their ranges): the core functions a study's `ablation` and `sensitivity` use."""

import numpy as np
import pytest

from gse.control import ANN_PARTS, AdaptiveNNController, PositionController, controller_from_name
from gse.errors import SimulationError
from gse.sim import ReferenceGait, draw_rig_overrides, simulate, uncertain_parameters
from gse.sim import _kernels as K
from gse.sim._run import prepare
from gse.sim._study import ablation_table, compact_metrics, ranking_table


def test_ann_parts_switch_the_controllers_terms():
    c = controller_from_name("ann", ["observer"])
    assert isinstance(c, AdaptiveNNController) and c.parts == ["observer"]
    assert (c.use_network, c.use_observer, c.use_hdp_torque) == (False, True, False)
    assert controller_from_name("ann").parts == list(ANN_PARTS)
    assert controller_from_name("ann", ["force_feedforward", "network"]).parts == ["network", "force_feedforward"]
    assert controller_from_name("ann").describe()["parts"] == list(ANN_PARTS)
    with pytest.raises(ValueError, match="unknown ANN part"):
        controller_from_name("ann", ["rbf"])
    with pytest.raises(ValueError, match="repeats"):
        controller_from_name("ann", ["observer", "observer"])
    with pytest.raises(ValueError, match="ANN controller only"):
        controller_from_name("position", ["observer"])
    assert isinstance(controller_from_name("position"), PositionController)


def test_the_ann_with_no_parts_is_direct_position_control(walk_1mps):
    """The baseline is the same law with the three parts off: same seed, same tracking to the bit."""
    a = simulate(walk_1mps, "otto-7e7", 1.0, "position", 10.0, 4, 72.5).metrics
    b = simulate(walk_1mps, "otto-7e7", 1.0, "ann", 10.0, 4, 72.5, ann_parts=[]).metrics
    assert b["ann_parts"] == []
    assert a["tracking"] == b["tracking"]
    assert a["interface"]["mean"] == b["interface"]["mean"]


def test_ablation_on_h1_at_1mps_the_force_feedforward_carries_the_gain(walk_1mps, captures):
    """7E7, 1.0 m/s, H1's synthetic capture (20 s), the ideal rig (docs/results.md's first ablation
    table; the realistic rig's is measured beside it there): the RBF network alone hardly changes the error, the
    force feed-forward alone removes most of it, all three parts the most; τ_HDP raises the GRF peak."""
    ref = ReferenceGait.from_recording(captures[1.0], side="right", mass_kg=72.5)
    cache: dict = {}

    def run(c, parts=None):
        return compact_metrics(simulate(walk_1mps, "otto-7e7", 1.0, c, 20.0, 1, 72.5, reference=ref, rig="ideal",
                                        ann_parts=parts, reference_cache=cache).metrics)

    base, full = run("position"), run("ann")
    parts = [{"prosthesis": "otto-7e7", "speed_mps": 1.0, "ann_parts": [p], **run("ann", [p])} for p in ANN_PARTS]
    rows = ablation_table({("otto-7e7", 1.0): base}, {("otto-7e7", 1.0): full}, parts)
    assert [r["parts"] for r in rows] == [["network"], ["observer"], ["force_feedforward"], list(ANN_PARTS)]
    x = {tuple(r["parts"]): r["position_percent"]["x"] for r in rows}
    assert abs(x[("network",)]) < 15.0
    assert x[("force_feedforward",)] > x[("observer",)] > x[("network",)]
    assert x[tuple(ANN_PARTS)] >= x[("force_feedforward",)] - 1.0
    ff = next(r for r in rows if r["parts"] == ["force_feedforward"])
    assert ff["grf_peak_n"] > 1.3 * ff["baseline_grf_peak_n"]
    assert len(cache) == 1  # one joint reference (inverse kinematics) served all five runs


def test_rig_overrides_set_the_plant_and_are_checked(walk_1mps):
    nominal, _, _ = prepare(walk_1mps, "otto-7e7", 1.0, "ann", 10.0, 1, 72.5)
    lp, _, _ = prepare(walk_1mps, "otto-7e7", 1.0, "ann", 10.0, 1, 72.5,
                       rig_overrides={"foot_contact_stiffness_scale": 2.0, "sole_friction_kinetic": 0.6,
                                      "robot_coulomb_friction_scale": 0.5, "plant_mass_scale": 1.3})
    pp0, pp1 = nominal.plant.pp, lp.plant.pp
    assert pp1[K.PP_CK] == pytest.approx(2.0 * pp0[K.PP_CK])
    assert pp1[K.PP_MUK] == 0.6
    np.testing.assert_allclose(pp1[K.PP_RC:K.PP_RC + 6], 0.5 * pp0[K.PP_RC:K.PP_RC + 6])
    m0 = [i.mass for i in nominal.plant.model.inertias][1:6]
    m1 = [i.mass for i in lp.plant.model.inertias][1:6]
    np.testing.assert_allclose(m1, np.array(m0) * 1.3 / 1.15)  # the plant's robot links heavier
    with pytest.raises(SimulationError, match="unknown parameter 'foot_stiffness'"):
        prepare(walk_1mps, "otto-7e7", 1.0, "ann", 10.0, 1, 72.5, rig_overrides={"foot_stiffness": 1.0})
    with pytest.raises(SimulationError, match="outside its stated range"):
        prepare(walk_1mps, "otto-7e7", 1.0, "ann", 10.0, 1, 72.5, rig_overrides={"sole_friction_static": 2.0})
    m = simulate(walk_1mps, "otto-7e7", 1.0, "ann", 10.0, 1, 72.5,
                 rig_overrides={"foot_contact_stiffness_scale": 2.0}).metrics
    assert m["rig_overrides"] == {"foot_contact_stiffness_scale": 2.0}


def test_uncertain_parameters_take_the_realistic_rigs_ranges_from_rig_parts():
    from gse.sim import RIG_PARTS

    real = {n: (lo, hi) for n, lo, hi in uncertain_parameters("realistic")}
    ideal = {n: (lo, hi) for n, lo, hi in uncertain_parameters("ideal")}
    assert set(ideal) < set(real)  # the ideal rig has no rig parts to draw
    ranged = {k: d["range"] for part in RIG_PARTS.values() for k, d in part["parameters"].items()
              if d["range"] is not None and not isinstance(d["range"][0], list) and k != "preload_m"}
    assert ranged and set(ranged) == set(real) - set(ideal)
    for k, r in ranged.items():
        assert real[k] == (r[0], r[1]), k  # one source of truth: the range RIG_PARTS states
    assert "force_noise_scale" not in real  # the sensor noise is drawn through RIG_PARTS' force_noise_n


def test_rig_part_overrides_become_the_rig_models_overrides(walk_1mps):
    nominal, _, _ = prepare(walk_1mps, "otto-7e7", 1.0, "ann", 10.0, 1, 72.5)
    lp, _, _ = prepare(walk_1mps, "otto-7e7", 1.0, "ann", 10.0, 1, 72.5,
                       rig_overrides={"encoder_bits": 14, "belt_regulation_s": 0.2, "sole_friction_kinetic": 0.6})
    assert lp.rig.overrides == {"encoder_bits": 14, "belt_regulation_s": 0.2}
    assert lp.plant.pp[K.PP_QRES] == pytest.approx(nominal.plant.pp[K.PP_QRES] * 2.0 ** 3)
    assert lp.plant.pp[K.PP_BELT_TAU] == 0.2 and nominal.plant.pp[K.PP_BELT_TAU] == 0.05
    assert lp.plant.pp[K.PP_MUK] == 0.6
    assert {a["name"] for a in lp.rig.assumptions() if a["overridden"]} == {"encoder_bits", "belt_regulation_s"}
    with pytest.raises(SimulationError, match="whole number"):
        prepare(walk_1mps, "otto-7e7", 1.0, "ann", 10.0, 1, 72.5, rig_overrides={"encoder_bits": 14.5})
    with pytest.raises(SimulationError, match="outside its stated range"):
        prepare(walk_1mps, "otto-7e7", 1.0, "ann", 10.0, 1, 72.5, rig_overrides={"deck_mass_kg": 50.0})
    with pytest.raises(SimulationError, match="rig part 'treadmill'"):
        prepare(walk_1mps, "otto-7e7", 1.0, "ann", 10.0, 1, 72.5, rig="ideal",
                rig_overrides={"belt_regulation_s": 0.2})


def test_draws_are_seeded_latin_hypercube_within_the_ranges():
    params = uncertain_parameters()
    assert len(params) >= 5 and all(lo < hi for _, lo, hi in params)
    a, b = draw_rig_overrides(20, seed=3), draw_rig_overrides(20, seed=3)
    assert a == b and a != draw_rig_overrides(20, seed=4)
    for name, lo, hi in params:
        xs = np.array([d[name] for d in a])
        assert xs.min() >= lo and xs.max() <= hi
        if name == "encoder_bits":  # a whole number: 20 strata over 8 values reach every value
            assert all(isinstance(d[name], int) for d in a) and set(xs) == set(range(13, 21)), name
            continue
        # one draw in each of the 20 strata of the (log-)range
        u = (np.log(xs / lo) / np.log(hi / lo)) if name.endswith("_scale") else (xs - lo) / (hi - lo)
        # (the draws keep 7 significant digits: a value on a stratum's edge may read 1e-6 below it)
        assert sorted(np.minimum(np.floor(u * 20 + 1e-5).astype(int), 19)) == list(range(20)), name
    s = draw_rig_overrides(16, seed=1, method="sobol")
    assert len(s) == 16 and all(set(d) == {p[0] for p in params} for d in s)
    with pytest.raises(SimulationError):
        draw_rig_overrides(4, method="grid")


def _row(p, s, fz, draw=None, si=10.0, err_mm=1.0):
    return {"prosthesis": p, "speed_mps": s, "controller": "ann", "draw": draw, "interface_fz_n": fz,
            "grf_peak_n": 300.0, "position_rmse_m": {"x": err_mm / 1000, "y": 0.0, "z": 0.0},
            "velocity_rmse_mps": {"x": 0.01, "y": 0.01, "z": 0.01}, "si_percent": {"hip_angle": si, "grf_vertical": -si}}


def test_ranking_counts_the_draws_that_keep_the_nominal_order():
    nominal = [_row("a", 1.0, 40.0), _row("b", 1.0, 50.0, si=5.0), _row("c", 1.0, 60.0, si=-20.0)]
    draws = []
    for d in range(10):
        # draws 0–6 keep a < b < c in fz; 7–9 swap a and b; c stays worst
        fa, fb = (40.0, 50.0) if d < 7 else (55.0, 45.0)
        draws += [_row("a", 1.0, fa, d), _row("b", 1.0, fb, d, si=5.0), _row("c", 1.0, 60.0 + d, d, si=-20.0)]
    draws.append({**_row("a", 1.0, 1.0, 10), "error": "unstable"})  # an incomplete draw is left out
    rows = ranking_table(nominal, draws, "ann")
    fz = next(r for r in rows if r["measure"] == "interface_fz_n" and r["speed_mps"] == 1.0)
    assert fz["order"] == ["a", "b", "c"] and fz["draws"] == 10
    assert fz["robust_fraction"] == pytest.approx(0.7) and fz["best_fraction"] == pytest.approx(0.7)
    assert {(p["better"], p["worse"]): p["fraction"] for p in fz["pairs"]} == \
        {("a", "b"): pytest.approx(0.7), ("a", "c"): 1.0, ("b", "c"): 1.0}
    si = next(r for r in rows if r["measure"] == "hip_angle_si_percent" and r["speed_mps"] is None)
    assert si["order"] == ["b", "a", "c"] and si["robust_fraction"] == 1.0  # |SI|: −20 % is the worst
    assert {r["measure"] for r in rows} == {"hip_angle_si_percent", "grf_si_percent", "interface_fz_n",
                                            "tracking_error_mm"}
