"""The plain-language verdicts of a capture, a simulated run and a study (gse.gait._verdict)."""

from gse.gait import capture_verdict, run_verdict, study_verdict

PAPER = {"position": {"x": 45.2, "y": 37.1, "z": 39.3}, "velocity": {"x": 38.9, "y": 27.6, "z": 40.5}}


def test_a_run_with_26_percent_stance_and_low_grf_is_called_implausible_naming_both():
    v = run_verdict({"stance_percent": 26.0, "grf": {"peak_n_per_kg": 6.5}}, stance_range=[51.5, 76.8])
    assert v.level == "bad"
    assert v.headline.startswith("Not plausible as walking")
    assert "stance 26 %" in v.headline and "6.5 N/kg" in v.headline
    assert "≈ 60 %" in v.headline  # says what a healthy walk does
    assert {"stance_low", "grf_low"} <= set(v.codes)
    assert any("locked" in p for p in v.points)  # the measured cause, quoted from docs/results.md
    assert any("Perry" in s for s in v.sources) and any("Winter" in s for s in v.sources)


def test_a_healthy_run_is_plausible_and_a_reference_outlier_only_unusual():
    good = run_verdict({"stance_percent": 61.0, "grf": {"peak_n_per_kg": 11.0}}, stance_range=[55.9, 68.7])
    assert good.level == "good" and good.headline.startswith("Plausible walking") and not good.codes
    odd = run_verdict({"stance_percent": 72.0, "grf": {"peak_n_per_kg": 11.0}}, stance_range=[55.9, 68.7])
    assert odd.level == "caution" and "3.3 points above" in odd.headline
    grf_only = run_verdict({"grf": {"peak_n_per_kg": 17.5}})  # 1.78 body weights
    assert grf_only.level == "bad" and "grf_high" in grf_only.codes and "stance" not in grf_only.headline
    assert run_verdict({}).level == "unknown"


def test_a_run_is_compared_with_the_same_captures_other_runs():
    others = [{"self": True, "label": "Otto 7E7, ANN control", "position_rmse_mm": 0.5},
              {"label": "Helix3D, ANN control", "stance_percent": 30.0, "grf_peak_n_per_kg": 12.0, "position_rmse_mm": 0.3},
              {"label": "RCM HDP, ANN control", "stance_percent": 62.0, "grf_peak_n_per_kg": 11.0, "position_rmse_mm": 0.9}]
    v = run_verdict({"stance_percent": 61.0, "grf": {"peak_n_per_kg": 11.0}, "tracking": {"position_rmse_m": {"x": 0.0005}}},
                    others=others)
    text = " ".join(v.points)
    assert "2 other runs" in text and "stance 30–62 %" in text and "1 of them is implausible" in text
    assert "number 2 of 3" in text and "Helix3D" in text
    alone = run_verdict({"stance_percent": 61.0}, others=[])
    assert any("No other run" in p for p in alone.points)


def test_a_capture_verdict_says_suitable_or_not_and_what_lies_outside_the_band():
    analysis = {"suitable": False,
                "suitability": {"hip_angle_si_percent": 24.0, "knee_angle_si_percent": 9.0},
                "reference": {"name": "Schwartz et al. 2008, free walking"},
                "reference_comparison": {"curves": [
                    {"quantity": "knee_angle", "side": "left", "units": "deg", "rms_difference": 9.0,
                     "mean_offset": -8.0, "within_1sd_percent": 20.0},
                    {"quantity": "hip_angle", "side": "left", "units": "deg", "rms_difference": 2.0,
                     "mean_offset": 0.3, "within_1sd_percent": 90.0}],
                    "stance": [{"side": "left", "stance_percent": 72.0, "reference_range": [55.9, 68.7],
                                "within": False}]}}
    v = capture_verdict(analysis, {"knee_angle": "Knee flexion angle", "hip_angle": "Hip flexion angle"})
    assert v.level == "bad" and "Not suitable" in v.headline
    text = " ".join(v.points)
    assert "hip-angle |SI| 24.0 % (limit < 20 %, 4.0 points over)" in text
    assert "Knee flexion angle (left side): inside the reference band for only 20 %" in text
    assert "8.0 deg below" in text and "3.3 points above the reference's 55.9–68.7 %" in text
    assert "hip flexion angle (left)" in text  # what is fine is said too
    ok = capture_verdict({"suitable": True, "suitability": {"hip_angle_si_percent": 5.0, "knee_angle_si_percent": 4.0}})
    assert ok.level == "good" and ok.headline.startswith("Suitable for the robot")
    flagged = capture_verdict({"suitable": True, "suitability": {"hip_angle_si_percent": 5.0, "knee_angle_si_percent": 4.0},
                               "plausibility": {"flags": [{"code": "grf_per_body_weight", "severity": "implausible",
                                                           "message": "The vertical GRF peaks at 2.10 body weights: x."}]}})
    assert flagged.level == "bad" and "2.10 body weights" in flagged.headline
    assert capture_verdict(None).level == "unknown"


def test_a_study_verdict_states_the_gap_from_the_paper_per_axis_and_its_explanation():
    rows = [{"speed_mps": 1.0, "position_percent": {"x": 88.7, "y": 68.8, "z": 40.9}},
            {"speed_mps": 1.0, "position_percent": {"x": 91.0, "y": 72.0, "z": 43.0}},
            {"speed_mps": 0.5, "position_percent": {"x": 10.0, "y": 10.0, "z": 10.0}}]
    runs = [{"stance_percent": 30.0, "grf_peak_n_per_kg": 9.0}, {"stance_percent": 60.0, "grf_peak_n_per_kg": 11.0}]
    v = study_verdict(rows, PAPER, runs=runs, rig="ideal")
    assert v.level == "caution"
    assert v.headline.startswith("Differs from the paper (larger in x, y; close in z)")
    assert "89–91 % in x (paper 45 %)" in v.headline and "41–43 % in z (paper 39 %)" in v.headline
    assert any(p.startswith("Why larger (docs/results.md") and "τ_HDP" in p and "backlash" in p for p in v.points)
    assert any(p.startswith("1 of the 2 runs are not plausible") for p in v.points)
    realistic = study_verdict(rows, PAPER, rig="realistic")
    assert any("realistic rig" in p for p in realistic.points)
    smaller = study_verdict([{"speed_mps": 1.2, "position_percent": {"x": 50.0, "y": 10.0, "z": 35.0}}], PAPER)
    assert "smaller in y" in smaller.headline and "smaller_than_paper" in smaller.codes
    assert any("no runs at 1 m/s" in p for p in smaller.points)
    close = study_verdict([{"speed_mps": 1.0, "position_percent": {"x": 50.0, "y": 40.0, "z": 35.0}}], PAPER)
    assert close.level == "good" and close.headline.startswith("Close to the paper")
    assert study_verdict([], PAPER).level == "unknown"


def test_a_bypass_verdict_reads_each_joint_against_the_papers_testers():
    from gse.gait import bypass_verdict

    v = bypass_verdict({"knee": 4.0, "ankle": 9.5}, {"knee": [3.1, 5.2, 4.4], "ankle": [4.0, 6.1, 5.0]})
    assert v.level == "caution" and "in ankle" in v.headline
    assert "Knee: RMSD 4.0° against the benchmark, within the paper's 3.1–5.2°" in v.points[0]
    assert "above the paper's 4.0–6.1°" in v.points[1]
    assert bypass_verdict({"knee": 2.0}, {"knee": [3.1, 5.2]}).level == "good"
    assert bypass_verdict({}, None).level == "unknown"


def test_a_low_grf_with_an_ordinary_stance_is_not_given_the_short_stance_cause():
    # stance 57 %, vertical GRF 5.2 N/kg: the locked-knee cause explains a 27–35 % stance, not this run
    v = run_verdict({"stance_percent": 57.0, "grf": {"peak_n_per_kg": 5.2}}, stance_range=[51.5, 76.8])
    assert v.level == "bad" and v.codes[:1] == ["grf_low"]
    assert not any("locked" in p for p in v.points) and "known_cause_locked_knee" not in v.codes
    assert any("13–28 % of body weight" in p and "No cause specific" in p for p in v.points), v.points
    assert "grf_low_position_driven" in v.codes
    both = run_verdict({"stance_percent": 26.0, "grf": {"peak_n_per_kg": 5.2}})
    assert "known_cause_locked_knee" in both.codes and "grf_low_position_driven" not in both.codes
    runs = [{"stance_percent": 30.0, "grf_peak_n_per_kg": 9.0}, {"stance_percent": 57.0, "grf_peak_n_per_kg": 5.2},
            {"stance_percent": 58.0, "grf_peak_n_per_kg": 5.0}, {"stance_percent": 60.0, "grf_peak_n_per_kg": 11.0},
            {"stance_percent": 85.0, "grf_peak_n_per_kg": 11.0}]  # a long stance is not a short one
    study = study_verdict([{"speed_mps": 1.0, "position_percent": {"x": 50.0, "y": 40.0, "z": 35.0}}], PAPER,
                          runs=runs)
    text = next(p for p in study.points if p.startswith("4 of the 5 runs are not plausible"))
    assert "1 with a short stance; known cause" in text and "locked" in text
    assert "2 with an ordinary stance but a low vertical GRF peak" in text and "13–28 %" in text
