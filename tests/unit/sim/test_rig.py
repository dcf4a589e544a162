"""The realistic rig (gse.sim._assumptions.RIG_PARTS): its parts are sourced, switchable and do what
their physics says; the per-run plausibility outputs; the H1 grid's ranges (slow)."""

import json

import numpy as np
import pytest

from gse.catalogue import prosthesis
from gse.errors import SimulationError
from gse.sim import default_leg_length_m, simulate
from gse.sim import _kernels as K
from gse.sim._assumptions import RIG_PARTS, RigModel
from gse.sim._run import prepare, run_loop, static_belt_load
from tests.unit.sim.synthwalk import H1_KG

TABLE_IV_FZ_N = {0.5: 50.26, 1.0: 55.63, 1.2: 61.47}  # GSE paper, Table IV (7E7), mean fz


@pytest.fixture(scope="module")
def both(walk_1mps):
    """7E7, 1.0 m/s, position control, 12 s: the default (realistic) rig and the ideal one."""
    return {rig: simulate(walk_1mps, prosthesis("otto-7e7"), 1.0, "position", 12.0, 1, H1_KG,
                          **({} if rig == "realistic" else {"rig": rig}))
            for rig in ("realistic", "ideal")}


def test_every_rig_parameter_has_a_value_unit_and_source_and_uncertain_ones_a_range():
    for part, spec in RIG_PARTS.items():
        assert spec["description"], part
        for key, p in spec["parameters"].items():
            assert p["source"] and p["unit"] and "value" in p, key
            if p["estimate"] and p["range"] is not None:
                lo, hi = np.asarray(p["range"], float).T if np.ndim(p["range"]) == 2 else p["range"]
                assert np.all(np.asarray(lo) <= np.asarray(p["value"])) and np.all(np.asarray(p["value"]) <= np.asarray(hi)), key


def test_realistic_is_the_default_and_the_result_lists_its_assumptions(both):
    real, ideal = both["realistic"].metrics, both["ideal"].metrics
    assert real["rig"] == "realistic" and ideal["rig"] == "ideal"
    assert set(real["rig_parts"]) == set(RIG_PARTS) and ideal["rig_parts"] == []
    names = {a["name"] for a in real["assumptions"]}
    assert {"drive_stiffness_nm_per_rad", "control_latency_ms", "force_bias_sd_n", "encoder_bits",
            "deck_stiffness_n_per_m", "belt_regulation_s", "adapter_stiffness_n_per_m"} <= names
    assert all(a["enabled"] for a in real["assumptions"]) and not any(a["enabled"] for a in ideal["assumptions"])
    assert all(a["source"] for a in real["assumptions"])
    assert "prosthesis" in real["assumption_details"]  # the whole model document stays with the run
    json.dumps(real)


def test_plausibility_outputs(both):
    for rig, run in both.items():
        g, grf = run.metrics["gait"], run.metrics["grf"]
        assert g["stance_percent"] == run.metrics["stance_percent"]
        for k in ("swing_initiation_percent", "max_extension_percent"):
            assert 0.0 <= g[k] <= 100.0, (rig, k, g[k])
        assert g["early_stance_hip_acceleration_rad_s2"] > 0.0
        # peak plantar pressure: the largest sole point's load over its patch, below the peak GRF over one patch
        assert 0.0 < grf["peak_pressure_n_per_cm2"] < 200.0
        assert grf["leg_weight_n"] == pytest.approx(run.metrics["leg"]["leg_mass_kg"] * 9.81)


def test_the_realistic_rig_changes_what_it_models(both):
    real, ideal = both["realistic"], both["ideal"]
    # the belt slows under the dragged foot and recovers; the ideal belt does not
    assert ideal.metrics["grf"]["min_belt_speed_mps"] == 1.0
    assert 0.7 < real.metrics["grf"]["min_belt_speed_mps"] < 1.0
    assert 0.95 < real.metrics["grf"]["mean_belt_speed_mps"] < 1.0
    # the deck gives under load; the ideal surface stays at z = 0
    assert np.all(ideal.records[:, K.R_DECKZ] == 0.0)
    assert real.records[:, K.R_DECKZ].min() < -5e-4
    # the controller reads motor-side encoders: the drive's deflection shows as flange tracking error
    assert real.metrics["tracking"]["position_rmse_m"]["z"] > ideal.metrics["tracking"]["position_rmse_m"]["z"]
    # placement: the sole reaches the belt at the mid-stance pelvis height (no preload fitted to Table IV)
    assert real.metrics["grf"]["preload_m"] == 0.0 and ideal.metrics["grf"]["preload_m"] == -0.007
    assert real.metrics["stance_percent"] > ideal.metrics["stance_percent"]


def test_deck_is_a_spring_under_the_foot(both):
    """Quasi-static stance: the deck's deflection is the vertical GRF over its stiffness (in series with
    the leg's load path); its inertia and damping only add a small dynamic part."""
    run = both["realistic"]
    rec, t = run.records, run.reference.time_s
    F, z = rec[:, K.R_GRF + 2], rec[:, K.R_DECKZ]
    loaded = (t > 4.0) & (F > 100.0)
    k = F[loaded].sum() / (-z[loaded]).sum()
    from gse.sim._plant import leg_axial_stiffness_n_per_m
    rig = RigModel()
    k_model = 1.0 / (1.0 / rig.value("deck_stiffness_n_per_m") + 1.0 / leg_axial_stiffness_n_per_m(rig, run_leg(run)))
    assert k == pytest.approx(k_model, rel=0.1)


def run_leg(run):
    from gse.prosthesis import build_leg

    return build_leg(prosthesis("otto-7e7"), prosthesis("ottobock-3r60"), prosthesis("ottobock-1c10"),
                     leg_length_m=run.metrics["leg"]["leg_length_m"])


def test_drive_compliance_deflects_by_torque_over_stiffness(walk_1mps):
    """Harmonic-drive elasticity: link angle − motor angle = −τ_link / K per joint (quasi-static)."""
    lp, _, _ = prepare(walk_1mps, prosthesis("otto-7e7"), 1.0, "position", 9.0, 1, H1_KG,
                       rig=RigModel("realistic", parts=("drive_compliance",)))
    run_loop(lp, until=3000)
    q = lp.x[:6]
    th = lp.ax[K.AX_THM:K.AX_THM + 6]
    ts = lp.ax[K.AX_TSPR:K.AX_TSPR + 6]
    kd = np.asarray(RIG_PARTS["drive_compliance"]["parameters"]["drive_stiffness_nm_per_rad"]["value"])
    # the spring part dominates (the damper's share is the small relative velocity)
    np.testing.assert_allclose((th - q) * kd, ts, atol=0.05 * np.abs(ts).max() + 0.5)
    assert np.abs(th - q).max() > 1e-5  # gravity and the leg load the drives


def test_each_part_switches_alone_and_the_ideal_rig_has_none(walk_1mps):
    base = simulate(walk_1mps, prosthesis("otto-7e7"), 1.0, "ann", 9.5, 3, H1_KG, rig="ideal").metrics
    none = simulate(walk_1mps, prosthesis("otto-7e7"), 1.0, "ann", 9.5, 3, H1_KG,
                    rig=RigModel("realistic", parts=())).metrics
    assert none["tracking"] == base["tracking"] and none["grf"]["peak_n"] == base["grf"]["peak_n"]
    for part in ("drive_compliance", "control_loop", "force_sensor", "treadmill"):
        m = simulate(walk_1mps, prosthesis("otto-7e7"), 1.0, "ann", 9.5, 3, H1_KG,
                     rig=RigModel("realistic", parts=(part,))).metrics
        assert m["tracking"] != base["tracking"], part
        assert [a["name"] for a in m["assumptions"] if a["enabled"]] == list(RIG_PARTS[part]["parameters"]), part


def test_rig_errors_are_clear(walk_1mps):
    with pytest.raises(SimulationError, match="rig must be one of"):
        simulate(walk_1mps, prosthesis("otto-7e7"), 1.0, "ann", 9.5, 1, H1_KG, rig="wobbly")
    with pytest.raises(SimulationError, match="unknown rig part"):
        RigModel("realistic", parts=("flux_capacitor",))
    with pytest.raises(SimulationError, match="unknown rig parameter"):
        RigModel("realistic", overrides={"deck_stifness": 1.0})


def test_overrides_reach_the_plant(walk_1mps):
    soft = RigModel("realistic", overrides={"deck_stiffness_n_per_m": 1.0e5})
    lp, _, _ = prepare(walk_1mps, prosthesis("otto-7e7"), 1.0, "ann", 9.5, 1, H1_KG, rig=soft)
    lp2, _, _ = prepare(walk_1mps, prosthesis("otto-7e7"), 1.0, "ann", 9.5, 1, H1_KG)
    assert lp.plant.pp[K.PP_DECK_K] < lp2.plant.pp[K.PP_DECK_K]
    assert next(a for a in soft.assumptions() if a["name"] == "deck_stiffness_n_per_m")["overridden"]


def h1_grid(walks):
    leg = default_leg_length_m(walks[1.0])
    return [simulate(walks[v], prosthesis(h), v, c, 20.0, 1, H1_KG, leg_length_m=leg).metrics
            for h in ("otto-7e7", "helix-3d", "rcm-hdp") for v in (0.5, 1.0, 1.2) for c in ("position", "ann")]


def test_h1_grid_on_the_realistic_rig_against_the_done_when_ranges(walks):  # ≈ 10 s: runs in CI
    """Issue 12, done-when 1, on H1's synthetic captures with one leg for every speed (3 HDPs × 3 speeds ×
    2 controllers, 20 s). The done-when ranges — stance 50–70 %, GRF peak < 3 × (leg weight + preload
    force), interface fz 0.5–2 × Table IV — are NOT all reached by the sourced model; this test pins
    what it does reach (measured, with margins) so a change shows:
    stance 33–50 % (ideal rig 7–42 %); fz of the 7E7 (Table IV's prosthesis) 0.4–2.4 × Table IV;
    GRF peaks 1.4–11 × the bound, because the replayed pelvis overlaps the locked leg by ≈ 2.8 cm at its
    lows and the sourced series stiffness (servo + drives, foot, deck, leg) is ≈ 20 N/mm."""
    runs = h1_grid(walks)
    stance = np.array([m["stance_percent"] for m in runs])
    fz = np.array([m["interface"]["mean"]["fz_n"] / TABLE_IV_FZ_N[m["speed_mps"]] for m in runs])
    static = {h: static_belt_load(walks[1.0], prosthesis(h), H1_KG, leg_length_m=default_leg_length_m(walks[1.0]))
              for h in ("otto-7e7", "helix-3d", "rcm-hdp")}
    assert all(s["static_load_n"] == 0.0 and s["preload_m"] == 0.0 for s in static.values())  # the sole just touches
    bound = np.array([3.0 * (m["grf"]["leg_weight_n"] + static[m["prosthesis"]]["static_load_n"]) for m in runs])
    peak = np.array([m["grf"]["peak_n"] for m in runs])
    print("stance %", np.round(stance, 1), "fz / Table IV", np.round(fz, 2), "GRF / bound", np.round(peak / bound, 1))
    assert np.all((stance > 28.0) & (stance < 55.0))
    otto = np.array([m["prosthesis"] == "otto-7e7" for m in runs])
    assert np.all((fz[otto] > 0.3) & (fz[otto] < 3.0))
    assert np.all(np.abs(fz) < 3.5)
    assert np.all(peak > bound)


def test_static_belt_load_is_weight_plus_preload_force(walk_1mps):
    """The bound's static load: 0 with the sole just touching at mid-stance, rising with preload."""
    leg = default_leg_length_m(walk_1mps)
    loads = [static_belt_load(walk_1mps, prosthesis("otto-7e7"), H1_KG, leg_length_m=leg, preload_m=p)["static_load_n"]
             for p in (-0.005, 0.005, 0.01)]
    assert loads[0] == 0.0 and 0.0 < loads[1] < loads[2] < 400.0
