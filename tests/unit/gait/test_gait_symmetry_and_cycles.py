"""Symmetry index, cycle normalisation and the analysis document on hand-built recordings."""

import json
import warnings

import numpy as np
import pytest

from gse.gait import PERCENT, analyze, cycle_band, detect_events, gait_cycles, si_undefined_reason, symmetry_index
from gse.recording import Recording, Stream

STRIDE_S = 1.2
STANCE_S = 0.75
RAMP_S = 0.05
LOAD_N = 700.0


def test_symmetry_index_by_hand():
    assert symmetry_index(12.0, 8.0) == pytest.approx(40.0)  # 2·4/20
    assert symmetry_index(8.0, 12.0) == pytest.approx(-40.0)  # the prosthetic (left) side dominates
    assert symmetry_index(35.0, 35.0) == 0.0
    assert symmetry_index(1.0, 3.0) == pytest.approx(-100.0)
    np.testing.assert_allclose(symmetry_index([40.0, 30.0], [30.0, 40.0]), [200 / 7, -200 / 7])


def test_symmetry_index_guards_near_zero_denominators():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        si = symmetry_index([0.0, 1.0, 5.0, np.nan], [0.0, -1.0, 3.0, 2.0])
    assert np.isnan(si[[0, 1, 3]]).all() and si[2] == pytest.approx(50.0)
    assert not np.isinf(si).any()
    assert "near zero" in si_undefined_reason(1.0, -1.0)
    assert si_undefined_reason(5.0, 3.0) is None


def walking(hip_amp_deg={"right": 20.0, "left": 20.0}, knee_amp_deg={"right": 30.0, "left": 30.0},
            n_strides=6, offset_left=0.5):
    """Both feet: trapezoid stances every STRIDE_S; hip = A·cos, knee = B·(1 − cos)/2 over each cycle."""
    rate_f, rate_k = 1000.0, 200.0
    duration = (n_strides + 1) * STRIDE_S
    tf = np.arange(int(duration * rate_f) + 1) / rate_f
    tk = np.arange(int(duration * rate_k) + 1) / rate_k
    rec = Recording(meta={"subject_mass_kg": 70.0})
    cols = {}
    for side, shift in (("right", 0.1), ("left", 0.1 + offset_left * STRIDE_S)):
        hs = shift + STRIDE_S * np.arange(n_strides)
        fz = np.zeros_like(tf)
        for h in hs:
            fz = np.maximum(fz, np.interp(tf, [h, h + RAMP_S, h + STANCE_S - RAMP_S, h + STANCE_S],
                                          [0, LOAD_N, LOAD_N, 0], left=0, right=0))
        rec.add(Stream(f"grf_{side}", np.column_stack([0 * fz, 0 * fz, fz]), ["fx", "fy", "fz"], rate_f, "N"))
        phase = 2 * np.pi * (tk - shift) / STRIDE_S
        s = side[0]
        cols[f"hip_flexion_{s}"] = np.radians(hip_amp_deg[side]) * np.cos(phase)
        cols[f"knee_flexion_{s}"] = np.radians(knee_amp_deg[side]) * (1 - np.cos(phase)) / 2
    rec.add(Stream("joint_angles", np.column_stack(list(cols.values())), list(cols), rate_k, "rad", "joint"))
    return rec


def test_cycles_are_normalised_between_consecutive_heel_strikes():
    rec = walking()
    events = detect_events(rec)
    band = cycle_band(rec, events, "hip_angle", "right")
    # detected heel strikes sit 20/700·RAMP_S after the true ones; shift the expectation likewise
    lag = 2 * np.pi * (RAMP_S * 20 / LOAD_N) / STRIDE_S
    expected = np.radians(20.0) * np.cos(2 * np.pi * PERCENT / 100 + lag)
    assert band.n == 5 and band.curves.shape == (5, 101)
    np.testing.assert_allclose(band.mean, expected, atol=np.radians(0.05))
    assert band.to_dict()["units"] == "deg"
    assert band.to_dict()["mean"][0] == pytest.approx(20.0 * np.cos(lag), abs=0.05)


def test_a_cycle_the_signal_does_not_cover_or_with_a_gap_is_left_out():
    rec = walking()
    ja = rec.stream("joint_angles")
    ja.data[int(2.0 * ja.rate_hz), :] = np.nan  # inside the second right cycle (1.1–2.3 s)
    band = cycle_band(rec, detect_events(rec), "knee_angle", "right")
    assert band.n == 4
    assert all(not (c.start_s < 2.0 < c.end_s) for c in band.cycles)


def test_analysis_document_by_hand():
    rec = walking(hip_amp_deg={"right": 20.0, "left": 15.0}, knee_amp_deg={"right": 30.0, "left": 28.0})
    result = analyze(rec)
    doc = json.loads(json.dumps(result.to_dict(), allow_nan=False))
    # INTERFACE.md /trials/{id}/analysis
    assert {"events", "cycles", "spatiotemporal", "symmetry", "suitable", "suitability"} <= set(doc)
    assert set(doc["events"][0]) == {"side", "heel_strike_s", "toe_off_s", "source"}
    assert doc["events"][0]["source"] == "plate"
    assert {"cadence_steps_per_min", "stride_time_s", "stance_percent"} <= set(doc["spatiotemporal"])
    assert all({"parameter", "summary", "si_percent_mean", "si_percent_sd", "n_cycles"} <= set(s)
               for s in doc["symmetry"])
    assert {"hip_angle_si_percent", "knee_angle_si_percent"} <= set(doc["suitability"])
    band = result.cycles["grf_vertical"]["left"].to_dict()  # /trials/{id}/cycles?stream=grf_vertical&side=left
    assert {"percent", "mean", "sd", "n", "units"} <= set(band) and band["percent"] == list(range(101))
    assert doc["cycles"] == {"left": 5, "right": 5}
    st = doc["spatiotemporal"]
    assert st["stride_time_s"] == pytest.approx(STRIDE_S, abs=1e-6)
    assert st["cadence_steps_per_min"] == pytest.approx(100.0, abs=1e-4)
    stance = 100 * (STANCE_S - 2 * RAMP_S * 20 / LOAD_N) / STRIDE_S
    assert st["stance_percent"]["right"] == pytest.approx(stance, abs=1e-6)
    hip = next(s for s in doc["symmetry"] if s["parameter"] == "hip_angle")
    assert hip["summary"] == "range"
    assert hip["si_percent_mean"] == pytest.approx(2 * 5 / 35 * 100, abs=0.05)  # ranges 40° vs 30°
    assert hip["n_cycles"] == 5 and hip["si_percent_sd"] == pytest.approx(0, abs=0.1)
    knee = next(s for s in doc["symmetry"] if s["parameter"] == "knee_angle")
    assert knee["si_percent_mean"] == pytest.approx(2 * 2 / 58 * 100, abs=0.05)
    grf = next(s for s in doc["symmetry"] if s["parameter"] == "grf_vertical")
    assert grf["summary"] == "peak" and grf["si_percent_mean"] == pytest.approx(0, abs=1e-9)
    assert doc["grf"]["left"]["peak_n"] == pytest.approx(LOAD_N)
    assert doc["grf"]["left"]["peak_n_per_kg"] == pytest.approx(LOAD_N / 70.0)
    assert doc["suitable"] is False  # hip 28.6 % ≥ 20 %
    assert doc["suitability"] == pytest.approx({**doc["suitability"], "hip_angle_si_percent": 200 / 7,
                                                "knee_angle_si_percent": 400 / 58}, abs=0.05)
    assert doc["mean_si_percent"] == pytest.approx(np.mean([s["si_percent_abs_mean"] for s in doc["symmetry"]]))
    assert analyze(walking()).suitable is True
    assert set(result.cycles) >= {"grf_vertical", "hip_angle", "hip_velocity", "knee_angle"}
    assert result.cycles["hip_velocity"]["left"].to_dict()["units"] == "deg/s"


def test_sides_half_a_cycle_apart_pair_cycle_by_cycle():
    rec = walking(offset_left=0.5)
    cycles = gait_cycles(detect_events(rec))
    assert [len(cycles["right"]), len(cycles["left"])] == [5, 5]
    assert analyze(rec).si("hip_angle").n_cycles == 5


def test_one_stance_per_foot_is_no_gait():
    rec = walking(n_strides=1)
    doc = analyze(rec).to_dict()  # issue 11: zero cycles with the reason, not a failure
    assert doc["cycles"] == {"left": 0, "right": 0}
    assert doc["no_cycle_reason"].startswith("no complete gait cycle")
