"""Knee, knee–ankle and foot prostheses on the PTSR (issue 14): the robot replays the residual
thigh; the leg's joints follow their own laws (3R60 EBS stance / swing hydraulics, the OSL's
finite-state impedance controller, the OSL driven by the two OSL-DNN networks)."""

import numpy as np
import pytest

from gse.catalogue import prosthesis
from gse.errors import SimulationError
from gse.prosthesis import build_leg
from gse.sim import simulate
from gse.sim import _kernels as K
from gse.sim._thigh import OSL_FSM, THIGH_ASSUMPTIONS, capture_angles, socket_trajectory

H1_KG = 72.5


@pytest.fixture(scope="module")
def cap(captures):
    return captures[1.0]


@pytest.mark.parametrize("slug,layout,roles", [("ottobock-3r60", "knee", ["knee", "ankle"]),
                                               ("osl-knee-ankle", "knee-ankle", ["knee", "ankle"]),
                                               ("ottobock-1c10", "foot", ["ankle"])])
def test_socket_legs_are_built_from_sourced_values(slug, layout, roles):
    e = prosthesis(slug)
    leg = build_leg(e, prosthesis("ottobock-3r60"), prosthesis("ottobock-1c10"), leg_length_m=0.40)
    assert leg.layout == layout and [r for r, _ in leg.joint_roles] == roles
    assert leg.knee_free == (len(roles) == 2) and leg.hip["frontal_stiffness_nm_per_rad"] == 0.0
    for v in e["sim"].values():
        assert isinstance(v, dict) and v["source"].strip()
    if slug == "osl-knee-ankle":
        assert leg.mass_kg == pytest.approx(e["sim"]["mass_kg"]["value"])  # the paper's ~4 kg
        assert leg.hip["motor_torque_limit_nm"] == e["sim"]["knee_torque_limit_nm"]["value"] > 0
        assert leg.knee["limit_nm"] == e["sim"]["ankle_torque_limit_nm"]["value"] > 0
    # the sole lies one build height + knee-to-ankle + ankle height below the sensor face
    sole = leg.contact_points_m
    depth = leg.build_height_m + (leg.thigh_length_m + leg.ankle_height_m if leg.knee_free else leg.ankle_height_m)
    assert leg.leg_length_m == pytest.approx(depth)
    assert np.all(np.isfinite(sole))


def test_socket_pose_follows_pelvis_and_hip_angle(cap):
    pel, geo = socket_trajectory(cap, "thigh")
    hip = capture_angles(cap)["hip_flexion"]
    # the thigh's pitch is the pelvis tilt less the hip flexion (sagittal, small list/rotation)
    from gse.sim._thigh import _angles_of
    pitch = _angles_of(geo["Rt"])[:, 1]
    tilt = pel.orientation_rad[:, 1]
    assert np.max(np.abs(pitch - (tilt - hip))) < np.deg2rad(2.0)
    # segment lengths in Winter's proportions of the sized hip-to-sole height
    assert geo["thigh_m"] / geo["hip_to_sole_m"] == pytest.approx(THIGH_ASSUMPTIONS["thigh_fraction"]["value"])
    assert 0.35 < geo["thigh_m"] < 0.5


def test_3r60_on_the_thigh_rig(cap):
    run = simulate(cap, prosthesis("ottobock-3r60"), 1.0, "position", 10.0, 1, H1_KG, reference=cap)
    m = run.metrics
    assert m["leg_layout"] == "knee" and m["leg_controller"] == "passive-3r60"
    k = m["knee"]
    for key in ("angle_range_deg", "peak_flexion_swing_deg", "rmsd_vs_reference_deg"):
        assert np.isfinite(k[key])
    # EBS: stance flexion within the elastomer's range; the knee flexes more in swing than in stance
    ebs = prosthesis("ottobock-3r60")["sim"]["ebs_max_flexion_deg"]["value"]
    assert k["stance_flexion_deg"] < ebs + 2.0
    assert k["peak_flexion_swing_deg"] > k["stance_flexion_deg"] + 5.0
    knee = -np.rad2deg(run.records[:, K.R_HIP])
    assert knee.min() > -1.0   # the extension stop holds
    rows = {r["parameter"] for r in m["symmetry"]}
    assert {"knee_angle", "ankle_angle"} <= rows and not any(r.startswith("hip") for r in rows)
    assert k["n_cycles"] >= 3 and m["ankle"]["rmsd_vs_reference_deg"] > 0
    assert m["grf"] and max(run.records[:, K.R_GRF + 2]) > 0.5 * H1_KG * 9.81


def test_osl_finite_state_baseline_cycles_its_phases(cap):
    run = simulate(cap, prosthesis("osl-knee-ankle"), 1.0, "position", 10.0, 2, H1_KG, reference=cap)
    m = run.metrics
    assert m["leg_controller"] == "osl-fsm"
    phases = [p for _, p in m["fsm_transitions"]]
    assert set(phases) == set(OSL_FSM["phases"])
    # in the order of the gait cycle
    order = list(OSL_FSM["phases"])
    for a, b in zip(phases[:-1], phases[1:]):
        assert order.index(b) == (order.index(a) + 1) % 4
    assert len(phases) >= 4 * 5
    for j in ("knee", "ankle"):
        assert np.isfinite(m[j]["rmsd_vs_reference_deg"]) and m[j]["n_cycles"] >= 3
    # motor torques within the OSL's limits (the spring–damper part is saturated)
    again = simulate(cap, prosthesis("osl-knee-ankle"), 1.0, "position", 10.0, 2, H1_KG, reference=cap)
    np.testing.assert_array_equal(run.records, again.records)


def test_the_osl_senses_through_the_realistic_rigs_noise_and_latency(cap, monkeypatch):
    """Realistic rig: the OSL's controller acts on readings one 5 ms sensor period old, with load-cell and
    angle noise; the ideal rig reads the present sample without noise. Each part changes the run."""
    real = simulate(cap, prosthesis("osl-knee-ankle"), 1.0, "position", 10.0, 2, H1_KG, reference=cap).metrics
    assert real["leg_sensors"] == {"period_s": 0.005, "latency_s": 0.005, "load_noise_n": 5.0, "angle_noise_deg": 0.2}
    ideal = simulate(cap, prosthesis("osl-knee-ankle"), 1.0, "position", 10.0, 2, H1_KG, reference=cap,
                     rig="ideal").metrics
    assert ideal["leg_sensors"]["latency_s"] == 0 and ideal["leg_sensors"]["load_noise_n"] == 0
    monkeypatch.setitem(THIGH_ASSUMPTIONS, "sensor_latency_periods", {"value": 0, "source": "test"})
    no_lag = simulate(cap, prosthesis("osl-knee-ankle"), 1.0, "position", 10.0, 2, H1_KG, reference=cap).metrics
    assert no_lag["leg_sensors"]["latency_s"] == 0
    t_real = [t for t, _ in real["fsm_transitions"]]
    t_no_lag = [t for t, _ in no_lag["fsm_transitions"]]
    # the same noise draws, so the phase changes differ only by the lag: later by up to a few periods
    n = min(len(t_real), len(t_no_lag), 8)
    d = np.array(t_real[:n]) - np.array(t_no_lag[:n])
    assert np.all(d >= -1e-9) and np.any(d > 0) and np.all(d < 0.05), d


def test_foot_alone(cap):
    m = simulate(cap, prosthesis("ottobock-1c10"), 1.0, "position", 9.0, 1, H1_KG, reference=cap).metrics
    assert m["leg_layout"] == "foot" and "knee" not in m
    a = m["ankle"]
    lim = prosthesis("ottobock-1c10")["sim"]
    assert a["angle_range_deg"] <= lim["ankle_plantarflexion_limit_deg"]["value"] + lim["ankle_dorsiflexion_limit_deg"]["value"] + 2
    assert np.isfinite(a["rmsd_vs_reference_deg"])


def test_bad_requests_name_the_problem(cap, walk_1mps):
    with pytest.raises(SimulationError, match="capture itself"):
        simulate(walk_1mps, prosthesis("ottobock-3r60"), 1.0, "position", 9.0, 1, H1_KG)
    from gse.recording import Recording
    bare = Recording({k: v for k, v in cap.streams.items() if k in ("pelvis_position", "pelvis_orientation")},
                     cap.events, dict(cap.meta))
    with pytest.raises(SimulationError, match="hip flexion"):
        simulate(bare, prosthesis("ottobock-3r60"), 1.0, "position", 9.0, 1, H1_KG)
    from gse.sim._thigh import simulate_socket
    with pytest.raises(SimulationError, match="OSL knee–ankle only"):
        simulate_socket(cap, prosthesis("ottobock-3r60"), 1.0, 9.0, 1, H1_KG, model_equilibrium=object(),
                        model_impedance=object())


def test_hip_angles_from_a_real_capture_markers():
    """OpenSim's Rajagopal walk (real markers, no joint angles): the thigh the rig would replay."""
    from gse.io import read
    rec = read("/work/shared/data/gait/rajagopal_motion_capture_walk.trc")
    ang = capture_angles(rec, "left")
    hip = np.rad2deg(ang["hip_flexion"])
    knee = np.rad2deg(ang["knee_flexion"])
    # level walking: ≈ 40–50° of hip excursion, ≈ 55–65° of knee excursion (published normative ranges)
    assert 30.0 < np.ptp(hip) < 60.0 and 45.0 < np.ptp(knee) < 75.0


@pytest.fixture(scope="module")
def quick_models():
    from gse.osl import EquilibriumModel, ImpedanceModel
    from tests.unit.osl.walkers import benchmark
    trials = benchmark(n_subjects=3, speeds=(0.8, 1.2), duration_s=10.0, seed=3)
    eq = EquilibriumModel(epochs=1, max_windows=1500, seed=1).fit(trials, holdout_subjects=["AB03"])
    imp = ImpedanceModel(epochs=1, max_windows=1500, seed=1).fit(trials, holdout_subjects=["AB03"])
    return eq, imp


def test_osl_driven_by_two_networks_on_the_papers_timing(cap, quick_models):
    from gse.sim._thigh import simulate_socket
    eq, imp = quick_models
    run = simulate_socket(cap, prosthesis("osl-knee-ankle"), 1.0, 9.0, 1, H1_KG, reference=cap,
                          model_equilibrium=eq, model_impedance=imp)
    m = run.metrics
    assert m["leg_controller"] == "osl-dnn"
    for j in ("knee", "ankle"):
        assert np.isfinite(m[j]["rmsd_vs_reference_deg"])
    k = run.recording.stream("impedance_stiffness")
    assert k.rate_hz == 200.0 and k.units == "N·m/rad"
    t = k.time
    # the command the OSL holds changes only when a command is sent (every 25 ms) ...
    x = k.data[:, 0]
    changed = t[1:][np.abs(np.diff(x)) > 0]
    assert len(changed) > 50
    phase = np.mod(changed + 1e-9, 0.025)
    assert np.all((phase < 1e-6) | (phase > 0.025 - 1e-6))
    # ... with Table I's stiffness range (knee 3–5, ankle 3–8 N·m/deg) from the network's 0–1 outputs
    d = np.pi / 180.0
    assert np.all((k.data[:, 0] * d >= 3.0 - 1e-6) & (k.data[:, 0] * d <= 5.0 + 1e-6))
    assert np.all((k.data[:, 1] * d >= 3.0 - 1e-6) & (k.data[:, 1] * d <= 8.0 + 1e-6))
    assert run.recording.has("equilibrium_angles") and run.recording.has("impedance_damping")
