import json

import numpy as np
import pytest

from gse.catalogue import prosthesis
from gse.control import AdaptiveNNController, PositionController
from gse.errors import SimulationError
from gse.robot import _dynamics as dyn
from gse.sim import (PelvicTrajectory, ReferenceGait, SimulationCancelled, StepDisturbance, simulate,
                     study_tables)
from gse.sim import _kernels as K
from gse.sim._run import prepare
from tests.unit.sim.synthwalk import H1_KG, capture


@pytest.fixture(scope="module")
def pair_1mps(walk_1mps, captures):
    """The 1.0 m/s 7E7 comparison on H1's synthetic capture (ideal rig): baseline and ANN, same trajectory and seed."""
    ref = ReferenceGait.from_recording(captures[1.0], side="right", mass_kg=H1_KG)
    return {c: simulate(walk_1mps, prosthesis("otto-7e7"), 1.0, c, 25.0, 1, H1_KG, reference=ref, rig="ideal")
            for c in ("position", "ann")}


def test_ann_beats_direct_position_control_in_every_axis_at_1mps(pair_1mps):
    b, a = pair_1mps["position"].metrics, pair_1mps["ann"].metrics
    red = study_tables([b, a])["reductions"][0]
    for axis in "xyz":
        assert red["position_percent"][axis] >= 30.0, red
        assert red["velocity_percent"][axis] >= 20.0, red
    assert red["p_value"] < 0.05 and red["n_strides"] >= 10


def test_result_shape_is_the_interface_and_json(pair_1mps):
    m = pair_1mps["ann"].metrics
    for k in ("tracking", "interface", "hip", "grf", "stance_percent", "symmetry", "simulated_time_s",
              "wall_time_s", "seed", "code_version"):
        assert k in m
    assert set(m["tracking"]["position_rmse_m"]) == {"x", "y", "z"}
    assert set(m["interface"]["mean"]) == {"fx_n", "fy_n", "fz_n", "tx_nm", "ty_nm", "tz_nm"}
    assert m["interface"]["frame"] == "sensor"
    for k in ("angle_range_deg", "moment_peak_nm_per_kg", "stance_work_j_per_kg"):
        assert np.isfinite(m["hip"][k])
    assert {e["parameter"] for e in m["symmetry"]} >= {"hip_angle", "hip_velocity", "grf_vertical"}
    json.dumps(m)
    rec = pair_1mps["ann"].recording
    assert rec.meta["source"] == "simulated"
    for s in ("pelvis_position", "pelvis_position_reference", "pelvis_orientation", "pelvis_orientation_reference",
              "robot_joint_reference", "robot_joint_positions", "robot_joint_torques", "joint_angles",
              "joint_velocities", "joint_moments", "grf_left", "cop_left", "interface_force", "interface_torque",
              "ann_terms"):
        assert rec.has(s), s
    assert rec.stream("interface_force").frame == "sensor"
    assert rec.stream("joint_angles").has("hip_flexion_l")
    assert len(rec.events) >= 10


def test_passive_hip_does_no_net_positive_stance_work(pair_1mps):
    for c in ("position", "ann"):
        assert pair_1mps[c].metrics["hip"]["stance_work_j_per_kg"] <= 0.0


def test_active_rcm_hdp_does_net_positive_stance_work(walk_1mps):
    m = simulate(walk_1mps, prosthesis("rcm-hdp"), 1.0, "ann", 14.0, 1, H1_KG).metrics
    assert m["hip"]["stance_work_j_per_kg"] > 0.02
    assert m["hip"]["extension_moment_peak_nm_per_kg"] > 0.1


def test_passive_legs_swing_and_land_at_every_speed(walks):
    """Ideal rig. Realism of the locked-knee leg on synthetic healthy captures: it swings (hip range and
    heel strike with the leg forward), the foot leaves the belt every stride, GRF stays below
    the robot's reach, and the robot is not saturated."""
    for v, walk in walks.items():
        run = simulate(walk, prosthesis("otto-7e7"), v, "ann", 16.0, 1, H1_KG, rig="ideal")
        m = run.metrics
        assert m["hip"]["angle_range_deg"] > (15.0 if v < 0.8 else 25.0), (v, m["hip"])
        assert 15.0 < m["stance_percent"] < 70.0, (v, m["stance_percent"])
        assert m["grf"]["peak_n"] < 1200.0 and m["torque_saturation_percent"] < 5.0, (v, m["grf"])
        t, r = run.reference.time_s, run.records
        late = t > 4.0
        assert np.rad2deg(r[late, K.R_HIP].max()) > 8.0  # the leg comes forward of the hip
        assert r[late, K.R_FOOTZ].max() > 0.005          # and the foot clears the belt


def test_deterministic_for_a_seed_and_seed_matters(walk_1mps):
    a = simulate(walk_1mps, prosthesis("otto-7e7"), 1.0, "ann", 9.5, 5, H1_KG)
    b = simulate(walk_1mps, prosthesis("otto-7e7"), 1.0, "ann", 9.5, 5, H1_KG)
    c = simulate(walk_1mps, prosthesis("otto-7e7"), 1.0, "ann", 9.5, 6, H1_KG)
    np.testing.assert_array_equal(a.records, b.records)
    assert not np.array_equal(a.records, c.records)


def test_ann_stays_bounded_over_60_s_on_a_30_s_capture():
    walk = PelvicTrajectory.from_recording(capture(1.0, seed=4))
    run = simulate(walk, prosthesis("otto-7e7"), 1.0, "ann", 60.0, 2, H1_KG)
    assert run.reference.loop and run.reference.loop["strides_per_loop"] >= 15  # replayed cyclically
    t = run.reference.time_s
    err = np.linalg.norm(run.records[:, K.R_POS:K.R_POS + 3] - run.reference.flange_pos_m, axis=1)
    mid = np.sqrt(np.mean(err[(t > 10) & (t < 30)] ** 2))
    late = np.sqrt(np.mean(err[t > 45] ** 2))
    assert np.all(np.isfinite(np.delete(run.records, [K.R_COP, K.R_COP + 1], axis=1)))
    assert late < 1.5 * mid and late < 0.005
    assert run.metrics["network_weight_norm"] < 1e3
    assert run.metrics["replay"]["period_s"] > 20.0


def test_observer_follows_an_injected_step_disturbance(walk_1mps):
    step = np.array([0.0, 15.0, 0.0, 0.0, 0.0, 0.0])
    ctrl = AdaptiveNNController(use_network=False)
    base = simulate(walk_1mps, prosthesis("otto-7e7"), 1.0, ctrl, 10.0, 1, H1_KG)
    dist = simulate(walk_1mps, prosthesis("otto-7e7"), 1.0, ctrl, 10.0, 1, H1_KG,
                    disturbance=StepDisturbance(tuple(step), 6.0))
    t = base.reference.time_s
    d = dist.records[:, K.R_TAUD + 1] - base.records[:, K.R_TAUD + 1]
    assert np.allclose(d[t < 6.0], 0.0)
    # L = 5/s: after 1 s (5 time constants) τ̂_d has taken up the step (the controller must supply −15 N·m)
    np.testing.assert_allclose(d[(t > 7.0) & (t < 10.0)].mean(), -15.0, rtol=0.1)


def test_replays_a_c3d_capture_through_the_readers(tmp_path):
    """The service's path: a synthetic capture written as C3D and read back (markers, force
    plates, pelvis pose from ASIS/PSIS) drives a run whose able-bodied reference is the capture."""
    from gse.io import read, write_c3d

    path = tmp_path / "H1_1.0mps.c3d"
    write_c3d(capture(1.0, seed=11, duration_s=20.0), path)
    rec = read(path)
    assert rec.has("pelvis_position") and rec.has("pelvis_orientation")
    traj = PelvicTrajectory.from_recording(rec)
    ref = ReferenceGait.from_recording(rec, side="right", mass_kg=H1_KG)
    m = simulate(traj, prosthesis("otto-7e7"), 1.0, "ann", 10.0, 3, H1_KG, reference=ref).metrics
    assert all(0 < x < 0.005 for x in m["tracking"]["position_rmse_m"].values())
    assert {e["parameter"] for e in m["symmetry"]} >= {"hip_angle", "grf_vertical"}
    assert m["n_strides"] >= 3


def test_free_3r60_knee_option(walk_1mps):
    """The free knee (swing-phase hydraulics, extension stop) instead of the tests' locked one."""
    run = simulate(walk_1mps, prosthesis("otto-7e7"), 1.0, "ann", 12.0, 1, H1_KG, knee_free=True)
    r, t = run.records, run.reference.time_s
    late = t > 4.0
    knee = np.rad2deg(r[late, K.R_KNEE])
    assert knee.min() > -1.0 and 5.0 < knee.max() < 130.0   # flexes, stopped at full extension
    assert np.all(np.isfinite(r[:, K.R_KNEE])) and run.metrics["leg"]["leg_mass_kg"] > 2.0
    ch = run.recording.stream("joint_angles").channels
    assert "knee_flexion_l" in ch and "hip_flexion_l" in ch
    again = simulate(walk_1mps, prosthesis("otto-7e7"), 1.0, "ann", 12.0, 1, H1_KG, knee_free=True)
    np.testing.assert_array_equal(r, again.records)


def test_bad_input_fails_at_once(walk_1mps):
    short = PelvicTrajectory(walk_1mps.time_s[:150], walk_1mps.position_m[:150], walk_1mps.orientation_rad[:150],
                             walk_1mps.heel_strikes_s[walk_1mps.heel_strikes_s < walk_1mps.time_s[149]])
    with pytest.raises(SimulationError, match="speed"):
        simulate(walk_1mps, prosthesis("otto-7e7"), 3.0, "ann", 9.5, 1, H1_KG)
    with pytest.raises(SimulationError, match="speed"):
        simulate(walk_1mps, prosthesis("otto-7e7"), 0.05, "ann", 9.5, 1, H1_KG)
    with pytest.raises(SimulationError, match="max support"):
        simulate(walk_1mps, prosthesis("otto-7e7"), 1.0, "ann", 9.5, 1, 110.0)
    with pytest.raises(SimulationError, match="whole strides"):
        simulate(short, prosthesis("otto-7e7"), 1.0, "ann", 9.5, 1, H1_KG)
    with pytest.raises(ValueError):
        simulate(walk_1mps, prosthesis("otto-7e7"), 1.0, "pid", 9.5, 1, H1_KG)
    # a knee is simulated on the replayed thigh (issue 14), which needs the capture, not its pelvis alone
    with pytest.raises(SimulationError, match="capture itself"):
        simulate(walk_1mps, prosthesis("ottobock-3r60"), 1.0, "ann", 9.5, 1, H1_KG)
    from gse.prosthesis import build_leg
    with pytest.raises(SimulationError, match="not a hip"):
        build_leg({"slug": "x", "component": "ankle"}, prosthesis("ottobock-3r60"), prosthesis("ottobock-1c10"))


def test_cancel_and_progress(walk_1mps):
    seen = []
    with pytest.raises(SimulationCancelled):
        simulate(walk_1mps, prosthesis("otto-7e7"), 1.0, "position", 9.5, 1, H1_KG,
                 progress=lambda f, msg: seen.append(f), should_stop=lambda: len(seen) >= 5)
    assert 0 < len(seen) <= 6 and seen == sorted(seen)


def test_lab_edited_sim_values_are_used(walk_1mps):
    hdp = prosthesis("otto-7e7")
    stiff = prosthesis("otto-7e7")
    stiff["sim"]["hip_stiffness_nm_per_rad"]["value"] = 60.0
    old = prosthesis("otto-7e7")  # an entry stored before the frontal-compliance keys existed
    for k in ("frontal_stiffness_nm_per_rad", "frontal_damping_nms_per_rad", "frontal_range_deg", "hip_coulomb_friction_nm"):
        del old["sim"][k]
    a = simulate(walk_1mps, hdp, 1.0, "position", 9.5, 1, H1_KG).metrics
    b = simulate(walk_1mps, stiff, 1.0, "position", 9.5, 1, H1_KG).metrics
    c = simulate(walk_1mps, old, 1.0, "position", 9.5, 1, H1_KG).metrics
    assert a["hip"] != b["hip"] and np.isfinite(c["hip"]["angle_range_deg"])
    assert b["assumption_details"]["prosthesis"]["sim"]["hip_stiffness_nm_per_rad"]["value"] == 60.0


def _wrench(plant, q, v, qdd):
    """Interface wrench (sensor frame) for a given plant state and joint accelerations, no contact."""
    JR, JP, INER, ARM = plant.chain
    n = len(q)
    R = np.empty((n, 3, 3)); o = np.empty((n, 3)); S = np.empty((n, 6)); IW = np.empty((n, 13))
    V = np.empty((n, 6)); C = np.empty((n, 6))
    dyn.aba_kinematics(JR, JP, INER, q, v, R, o, S, IW, V, C)
    A = np.empty((n, 6))
    base = np.array([0.0, 0.0, 9.81, 0.0, 0.0, 0.0])
    for i in range(n):
        A[i] = (A[i - 1] if i else base) + C[i] + S[i] * qdd[i]
    out_s, out_w = np.empty(6), np.empty(6)
    K.interface_wrench(plant.pp, R, o, IW, V, A, np.zeros((n, 6)), out_s, out_w)
    return out_s


def test_sensor_wrench_of_the_hanging_leg_is_newton_euler(walk_1mps):
    """Static: the leg's weight; hip spinning: the centrifugal pull along the leg; hip accelerating:
    the tangential reaction (thigh + shank + foot body, foot off the belt). At home the sensor frame
    is x forward, y left, z up."""
    lp, ref, _ = prepare(walk_1mps, prosthesis("otto-7e7"), 1.0, "position", 9.5, 1, H1_KG)
    plant = lp.plant
    ih = plant.joint_index["hip"]
    th = 0.3
    q = np.concatenate([plant.q_home, np.zeros(plant.model.nv - 6)])
    q[ih] = th
    m_leg = plant.leg.mass_kg
    thigh = plant.leg.thigh
    m_th, r_c, x_com = thigh.mass_kg, -thigh.com_m[1], thigh.com_m[0]  # frame H: y up, x forward
    z = np.zeros(len(q))
    static = _wrench(plant, q, z, z)
    np.testing.assert_allclose(static[:3], [0, 0, -9.81 * m_leg], atol=1e-9)
    e = np.zeros(len(q)); e[ih] = 1.0
    down = np.array([np.sin(th), 0.0, -np.cos(th)])       # along the leg, foot forward at flexion
    tangent = np.array([np.cos(th), 0.0, np.sin(th)])     # direction of flexion motion of the com
    np.testing.assert_allclose(_wrench(plant, q, e, z)[:3] - static[:3], m_th * (r_c * down + x_com * tangent),
                               atol=2e-3 * m_th)
    np.testing.assert_allclose(_wrench(plant, q, z, e)[:3] - static[:3], -m_th * (r_c * tangent - x_com * down),
                               atol=2e-3 * m_th)


def test_controllers_differ_only_in_network_observer_and_hdp():
    p, a = PositionController(), AdaptiveNNController()
    assert (p.k1_per_s, p.k2_nms_per_rad, p.gravity) == (a.k1_per_s, a.k2_nms_per_rad, a.gravity)
    cp_p = p.kernel_parameters((1,) * 6, 3.0, np.zeros(3), 1e-3)
    cp_a = a.kernel_parameters((1,) * 6, 3.0, np.zeros(3), 1e-3)
    from gse.control import _law as law
    for s, n in ((law.CP_K1, 6), (law.CP_K2, 6), (law.CP_TAU_LIM, 6), (law.CP_GRAV_NOM, 1)):
        assert np.array_equal(cp_p[s:s + n], cp_a[s:s + n])
    assert cp_p[law.CP_GRAV_NOM] == 1.0  # nominal gravity fed forward in both (the lead's decision)
    assert cp_p[law.CP_USE_NN] == cp_p[law.CP_USE_OBS] == cp_p[law.CP_USE_HDP] == 0.0
