"""The study evaluations' statistics on data with a known answer (Wilcoxon signed-rank, Holm), and the
Fig. 8/9/10 figures on constructed runs whose values are known."""

import numpy as np
import pytest
from scipy import stats

from gse.recording import Recording, Stream
from gse.sim import holm, paired_test, stride_curves, study_evaluation


def test_holm_known_values():
    # sorted 0.01, 0.03, 0.04 -> 3·0.01, max(0.03, 2·0.03), max(0.06, 1·0.04)
    assert holm([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])
    assert holm([0.5, None, 0.9]) == [1.0, None, 1.0]  # 2·0.5 caps at 1; None stays out of the family
    assert holm([0.4, 0.3]) == pytest.approx([0.6, 0.6])


def test_wilcoxon_exact_known_value():
    # ten paired strides, every difference positive and distinct: exact two-sided p = 2 / 2**10
    a = np.arange(10.0)
    b = a + np.arange(1, 11) * 0.1
    t = paired_test(a, b)
    assert t["n_pairs"] == 10 and t["p_value_raw"] == pytest.approx(2 / 2 ** 10)
    assert t["mean_difference"] == pytest.approx(0.55)
    # ranks 1..10, the two smallest negative: W = 3 -> the exact table's p
    d = np.arange(1, 11) * 1.0
    d[:2] *= -1
    assert paired_test(np.zeros(10), d)["p_value_raw"] == pytest.approx(stats.wilcoxon(d).pvalue)
    assert paired_test([1, 2, 3], [1, 2, 3])["p_value_raw"] == 1.0
    assert paired_test([1, 2], [3, 4])["p_value_raw"] is None


def _run(prosthesis, controller, hip_range_deg, mass=70.0, stance=None):
    n = len(hip_range_deg)
    return {"prosthesis": prosthesis, "speed_mps": 1.0, "controller": controller,
            "grf": {"peak_n": 700.0, "peak_n_per_kg": 10.0},
            "symmetry": [{"parameter": "hip_angle", "summary": "range", "reference_value": np.radians(40.0)}],
            "per_stride": {"hip_angle_range_deg": list(hip_range_deg), "stance_percent": stance or [60.0] * n,
                           "start_s": list(np.arange(n) * 1.0)}}


def test_symmetry_change_on_known_strides():
    # reference range 40°: position 30° every stride (SI = 2·10/70 = 28.57 %), ann 36° (SI = 2·4/76 = 10.53 %)
    n = 12
    pos = _run("otto-7e7", "position", 30.0 + 0.01 * np.arange(n))
    ann = _run("otto-7e7", "ann", 36.0 + 0.02 * np.arange(n))
    ev = study_evaluation([pos, ann])
    (row,) = ev["symmetry_change"]
    assert row["parameter"] == "hip_angle" and row["n_strides"] == n
    si_pos = 200 * (40 - (30 + 0.01 * np.arange(n))) / (70 + 0.01 * np.arange(n))
    si_ann = 200 * (40 - (36 + 0.02 * np.arange(n))) / (76 + 0.02 * np.arange(n))
    assert row["position_si_percent"] == pytest.approx(si_pos.mean())
    assert row["ann_si_percent"] == pytest.approx(si_ann.mean())
    # every stride's |SI| falls: the exact two-sided p of 12 same-sign distinct differences is 2/2**12
    assert row["p_value_raw"] == pytest.approx(2 / 2 ** 12) and row["p_value"] == pytest.approx(2 / 2 ** 12)
    (summary,) = ev["symmetry_change_summary"]
    assert summary["improvement_points"] == pytest.approx(si_pos.mean() - si_ann.mean())
    assert summary["paper_improvement_percent"] == 10.5
    assert "Wilcoxon" in ev["statistics"]["test"] and "Holm" in ev["statistics"]["correction"]


def _recording(hip_deg, fz, rate=100.0):
    r = Recording()
    r.add(Stream("joint_angles", np.radians(hip_deg)[:, None], ["hip_flexion_l"], rate, "rad", "joint"))
    r.add(Stream("grf_left", np.column_stack([np.zeros_like(fz), np.zeros_like(fz), fz]), ["fx", "fy", "fz"],
                 rate, "N", "lab"))
    return r


def test_fig8_and_fig9_figures_from_streams_with_known_values():
    rate, stride = 100.0, 1.0
    t = np.arange(0, 10.0, 1 / rate)
    phase = (t % stride) / stride
    # hip: cosine with its minimum (maximum extension) at 50 % of the stride; mean 10° (a) or 25° (b)
    hip_a = 10 + 20 * np.cos(2 * np.pi * phase)
    hip_b = 25 + 20 * np.cos(2 * np.pi * phase)
    fz_pos = np.where(phase < 0.62, 700.0, 0.0)  # foot leaves at 62 % (position control)
    fz_ann = np.where(phase < 0.60, 700.0, 0.0)  # and at 60 % (ann)
    starts = np.arange(0, 9.0, stride)
    ca = stride_curves(_recording(hip_a, fz_pos), starts, 9.0)
    assert np.nanmean(ca["swing_initiation_percent"]) == pytest.approx(62.0, abs=1.0)
    assert np.nanmean(ca["stance_percent"]) == pytest.approx(62.0, abs=1.0)
    runs = [_run("otto-7e7", "position", [40.0] * 9), _run("otto-7e7", "ann", [40.0] * 9),
            _run("rcm-hdp", "ann", [40.0] * 9)]
    curves = [ca, stride_curves(_recording(hip_a, fz_ann), starts, 9.0),
              stride_curves(_recording(hip_b, fz_ann), starts, 9.0)]
    ev = study_evaluation(runs, curves, reference_stance=[55.9, 68.7])
    kin = {(r["prosthesis"], r["controller"]): r for r in ev["hip_kinematics"]["runs"]}
    assert kin[("otto-7e7", "ann")]["mean_hip_angle_deg"]["mean"] == pytest.approx(10.0 + 20 / 101, abs=0.05)
    assert kin[("otto-7e7", "ann")]["max_extension_percent"]["mean"] == pytest.approx(50.0)
    (d,) = ev["hip_kinematics"]["hdp_differences"]
    assert (d["prosthesis_a"], d["prosthesis_b"]) == ("otto-7e7", "rcm-hdp")
    assert d["mean_angle_b_minus_a_deg"] == pytest.approx(15.0, abs=0.01)
    assert d["p_value_raw"] == pytest.approx(2 / 2 ** 9)  # nine strides, all +15°: 2 / 2**9
    phases = {(r["prosthesis"], r["controller"]): r for r in ev["gait_phases"]["runs"]}
    assert phases[("otto-7e7", "ann")]["swing_initiation_percent"]["mean"] == pytest.approx(60.0, abs=1.0)
    assert phases[("otto-7e7", "ann")]["mean_grf_n_per_kg"]["mean"] == pytest.approx(0.6 * 10.0, abs=0.15)
    assert phases[("otto-7e7", "ann")]["stance_within_reference"] is True
    diffs = {r["measure"]: r for r in ev["gait_phases"]["controller_differences"]}
    assert diffs["swing_initiation_percent"]["ann_minus_position"] == pytest.approx(-2.0, abs=1.0)
