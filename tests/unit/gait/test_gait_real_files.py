"""The analysis on the real OpenSim walking files: the README's stance times, and sane kinematics."""

import json

import numpy as np
import pytest

from gse.gait import analyze, detect_events
from gse.io import read

from tests.gait_data import GAIT_DATA as DATA, needs_gait_data

pytestmark = needs_gait_data

# README: (side, heel strike, toe off); None = still loaded at the last sample
GAIT2354 = [("right", 0.623, 1.405), ("right", 1.857, None), ("left", 0.003, 0.783), ("left", 1.25, 2.012)]
RAJAGOPAL = [("right", 0.274, 1.015), ("right", 1.418, 2.158), ("left", 0.842, 1.582)]


def stance_near(events, side, hs, to):
    """The detected stance of ``side`` whose toe off (or, if cut off, heel strike) is nearest."""
    if to is not None:
        cands = [e for e in events if e.side == side and e.toe_off_s is not None]
        return min(cands, key=lambda e: abs(e.toe_off_s - to))
    cands = [e for e in events if e.side == side and e.heel_strike_s is not None]
    return min(cands, key=lambda e: abs(e.heel_strike_s - hs))


@pytest.mark.parametrize("threshold, tol_s", [(30.0, 2 / 600), (20.0, 1 / 60)])
def test_gait2354_stance_times(threshold, tol_s):
    # the README's times are the 30 N crossings; at the default 20 N they move by under a marker frame
    rec = read(DATA / "opensim_gait2354_subject01_walk1_grf.mot")
    events = detect_events(rec, threshold_n=threshold)
    for side, hs, to in GAIT2354:
        e = stance_near(events, side, hs, to)
        if to is None:
            assert e.toe_off_s is None
        else:
            assert e.toe_off_s == pytest.approx(to, abs=tol_s)
        if threshold == 20.0 and hs == 0.003:
            # the left foot already carries 20.5 N at the first sample: at 20 N the file cuts that stance off
            assert e.heel_strike_s is None
        else:
            assert e.heel_strike_s == pytest.approx(hs, abs=tol_s)
    first = events[0]  # the file opens in a right stance the README leaves out
    assert (first.side, first.heel_strike_s) == ("right", None) and first.toe_off_s == pytest.approx(0.163, abs=0.006)


@pytest.mark.parametrize("threshold, tol_s", [(30.0, 2 / 2000), (20.0, 1 / 100)])
def test_rajagopal_stance_times(threshold, tol_s):
    events = detect_events(read(DATA / "rajagopal_grf_walk.mot"), threshold_n=threshold)
    assert len(events) == 3
    for side, hs, to in RAJAGOPAL:
        e = stance_near(events, side, hs, to)
        assert e.heel_strike_s == pytest.approx(hs, abs=tol_s)
        assert e.toe_off_s == pytest.approx(to, abs=tol_s)


def test_rajagopal_capture_analysis_from_markers_and_force():
    rec = read([DATA / "rajagopal_motion_capture_walk.trc", DATA / "rajagopal_grf_walk.mot"])
    result = analyze(rec, subject_mass_kg=75.0)
    doc = result.to_dict()
    assert doc["cycles"] == {"left": 0, "right": 1}
    assert result.grf["right"]["peak_n"] == pytest.approx(943, abs=15)  # README: ≈ 940 N
    st = doc["spatiotemporal"]
    assert 60 < st["stance_percent"]["right"] < 70
    assert 0.55 < st["step_length_m"]["right"] < 0.85 and 1.0 < st["speed_mps"] < 1.4
    hip = np.degrees(result.cycles["hip_angle"]["right"].mean)
    knee = np.degrees(result.cycles["knee_angle"]["right"].mean)
    assert 35 < np.ptp(hip) < 50
    assert 50 < np.ptp(knee) < 75 and 65 <= np.argmax(knee) <= 80
    assert doc["suitable"] is None  # one foot's cycle only: no pair to compare
    assert all(s["si_percent_mean"] is None and s["reason"] for s in doc["symmetry"])
    json.dumps(doc, allow_nan=False)


def test_the_analysis_lists_the_joint_angles_each_side_gives():
    """What a knee or foot on the rig needs: the gait2354 capture with its IK gives all three angles per
    side; its GRF file alone gives none."""
    ik = read([DATA / "opensim_gait2354_subject01_walk1.trc", DATA / "opensim_gait2354_subject01_walk1_grf.mot",
               DATA / "opensim_gait2354_subject01_walk1_ik.mot"])
    got = analyze(ik).to_dict()["joint_angles"]
    assert {s: sorted(v) for s, v in got.items()} == {s: ["ankle_dorsiflexion", "hip_flexion", "knee_flexion"]
                                                      for s in ("left", "right")}
    bare = read([DATA / "opensim_gait2354_subject01_walk1_grf.mot"])
    assert analyze(bare).to_dict()["joint_angles"] == {"right": [], "left": []}
