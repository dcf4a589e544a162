import numpy as np

from gse.catalogue import prosthesis
from gse.sim import ReferenceGait, simulate, study_tables


def _fake(p, s, c, pos, vel, fz):
    n = 12
    rng = np.random.default_rng(int(s * 10) + (c == "ann"))
    ps = {a: list(pos * (1 + 0.05 * rng.standard_normal(n))) for a in "xyz"}
    vs = {a: list(vel * (1 + 0.05 * rng.standard_normal(n))) for a in "xyz"}
    wr = {k: 1.0 for k in ("fx_n", "fy_n", "fz_n", "tx_nm", "ty_nm", "tz_nm")}
    wr["fz_n"] = fz
    return {"prosthesis": p, "speed_mps": s, "controller": c,
            "tracking": {"position_rmse_m": {a: pos for a in "xyz"}, "velocity_rmse_mps": {a: vel for a in "xyz"}},
            "interface": {"mean": wr, "sd": dict(wr), "frame": "sensor"},
            "per_stride": {"position_rmse_m": ps, "velocity_rmse_mps": vs},
            "symmetry": [{"parameter": "hip_angle", "summary": "range", "si_percent_mean": 10.0,
                          "si_percent_sd": 1.0, "n_cycles": n}]}


def test_study_tables_reductions_and_table_iv_layout():
    runs = []
    for p in ("otto-7e7", "helix-3d", "rcm-hdp"):
        for s in (0.5, 1.0, 1.2):
            runs.append(_fake(p, s, "position", 0.004, 0.04, 50 + 10 * s))
            runs.append(_fake(p, s, "ann", 0.002, 0.03, 50 + 10 * s))
    out = study_tables(runs)
    assert len(out["reductions"]) == 9
    r = out["reductions"][0]
    np.testing.assert_allclose(r["position_percent"]["x"], 50.0)
    np.testing.assert_allclose(r["velocity_percent"]["z"], 25.0)
    assert r["p_value"] < 1e-6
    assert len(out["interface_table"]) == 18 and out["interface_table"][0]["frame"] == "sensor"
    assert len(out["symmetry_table"]) == 18


def test_interface_trends_and_si_on_the_synthetic_subject(walks, captures):
    """Ideal rig. 7E7, ANN, H1's synthetic captures, each leg sized from its own capture: the mean sagittal
    interface torque τy rises with speed as in Table IV; the vertical load is compressive and of
    Table IV's order (tens of N); no lateral drag (τx small); the SI rows exist."""
    runs = {}
    for v in (0.5, 1.0, 1.2):
        ref = ReferenceGait.from_recording(captures[v], side="right", mass_kg=72.5)
        runs[v] = simulate(walks[v], prosthesis("otto-7e7"), v, "ann", 20.0, 1, 72.5, reference=ref,
                           rig="ideal").metrics
    mean = {v: m["interface"]["mean"] for v, m in runs.items()}
    assert mean[0.5]["ty_nm"] < mean[1.0]["ty_nm"] < mean[1.2]["ty_nm"]
    assert all(20.0 < m["fz_n"] < 150.0 for m in mean.values())
    assert all(abs(m["tx_nm"]) < 2.0 for m in mean.values())  # Table IV ≈ 0.3–0.4 N·m
    si = {e["parameter"]: e for e in runs[1.0]["symmetry"]}
    assert {"hip_angle", "hip_velocity", "grf_vertical"} <= set(si)
    assert np.isfinite(si["hip_angle"]["si_percent_mean"])
    table = study_tables(list(runs.values()))
    assert len(table["interface_table"]) == 3 and table["reductions"] == []


def test_one_leg_for_every_speed_gives_table_iv_rising_loads(walks):
    """Ideal rig. The paper's protocol: one 7E7 leg (sized at 1.0 m/s) for all speeds. The healthy pelvis walks
    lower the faster it goes (H1 synth mid-stance height 1.023 / 1.018 / 1.017 m), so the fixed leg
    presses harder: fz, |fx|, |fy| and τy rise 0.5 → 1.0 → 1.2 m/s as in Table IV."""
    from gse.sim._run import prepare

    leg = prepare(walks[1.0], prosthesis("otto-7e7"), 1.0, "ann", 8.0, 1, 72.5)[0].plant.leg.leg_length_m
    mean = {v: simulate(walks[v], prosthesis("otto-7e7"), v, "ann", 20.0, 1, 72.5, leg_length_m=leg, rig="ideal")
            .metrics["interface"]["mean"] for v in (0.5, 1.0, 1.2)}
    for key in ("fz_n", "ty_nm"):
        assert mean[0.5][key] < mean[1.0][key] < mean[1.2][key], (key, mean)
    for key in ("fx_n", "fy_n"):
        assert abs(mean[0.5][key]) < abs(mean[1.0][key]) < abs(mean[1.2][key]), (key, mean)


def test_ann_beats_the_baseline_for_every_hdp_and_speed(walks):
    """The paper's grid (3 HDPs × 0.5/1.0/1.2 m/s) on H1's synthetic captures: the ANN's position and
    velocity RMSE are below direct position control's in every axis of every cell."""
    runs = [simulate(walks[v], prosthesis(h), v, c, 20.0, 1, 72.5, rig="ideal").metrics
            for v in (0.5, 1.0, 1.2) for h in ("otto-7e7", "helix-3d", "rcm-hdp") for c in ("position", "ann")]
    red = study_tables(runs)["reductions"]
    assert len(red) == 9
    for r in red:
        assert min(r["position_percent"].values()) > 20.0, r
        assert min(r["velocity_percent"].values()) > 10.0, r
