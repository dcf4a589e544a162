"""Plausibility flags: plain-language notes for stance %, GRF per body weight and a body mass that the
file's forces contradict; quiet on ordinary walking, including a real capture."""

import numpy as np
import pytest

from gse.gait import analyze, implied_body_mass, plausibility_flags
from gse.recording import Recording, Stream
from gse.synth import demo_subject, synth_walk

from tests.gait_data import GAIT_DATA as DATA, needs_gait_data


def test_ordinary_walking_is_not_flagged():
    assert plausibility_flags(stance_percent={"left": 61.0, "right": 62.0},
                              grf_peak_n_per_kg={"left": 11.0, "right": 11.3}, mass_kg=72.0, implied_mass_kg=70.5,
                              stance_range=[55.9, 68.7]) == []


def test_each_flag_says_what_is_off():
    flags = plausibility_flags(stance_percent={"left": 85.0, "right": 70.0}, grf_peak_n_per_kg={"left": 25.0},
                               mass_kg=80.0, implied_mass_kg=60.0, stance_range=[55.9, 68.7],
                               reference_name="Schwartz et al. 2008, free walking")
    by = {(f["code"], f.get("side")): f for f in flags}
    assert by[("stance_percent", "left")]["severity"] == "implausible"
    assert "85.0 %" in by[("stance_percent", "left")]["message"]
    assert "outside 55.9–68.7 %" in by[("stance_percent", "right")]["message"]
    assert "2.55 body weights" in by[("grf_per_body_weight", "left")]["message"]
    mass = by[("body_mass_vs_grf", None)]["message"]
    assert "60.0 kg" in mass and "80.0 kg" in mass and "-25 %" in mass


def test_the_mass_a_treadmill_file_implies():
    """Generated treadmill walking of a 72.5 kg subject: the forces say so; a record of 95 kg is flagged."""
    subject = demo_subject("H1")
    rec = synth_walk(subject, 1.0, 12.0, seed=2)
    a = analyze(rec, subject_mass_kg=subject.mass_kg)
    strides = [c for cs in a.gait_cycles.values() for c in cs]
    m = implied_body_mass(rec, min(c.start_s for c in strides), max(c.end_s for c in strides))
    assert m == pytest.approx(subject.mass_kg, rel=0.05)
    flags = plausibility_flags(mass_kg=95.0, implied_mass_kg=m)
    assert [f["code"] for f in flags] == ["body_mass_vs_grf"]


def test_no_mass_from_plates_that_miss_steps():
    t = np.arange(0, 4, 0.01)
    r = Recording()
    for side, phase in (("left", 0.0), ("right", 0.5)):
        fz = np.where(((t + phase) % 2.0) < 0.6, 700.0, 0.0)  # most steps off the plates
        r.add(Stream(f"grf_{side}", np.column_stack([0 * t, 0 * t, fz]), ["fx", "fy", "fz"], 100.0, "N", "lab"))
    assert implied_body_mass(r, 0.0, 4.0) is None


@needs_gait_data
def test_a_real_overground_capture_is_not_flagged():
    from gse.io import read

    rec = read([DATA / "rajagopal_motion_capture_walk.trc", DATA / "rajagopal_grf_walk.mot"])
    a = analyze(rec, subject_mass_kg=75.3)  # the Rajagopal model's mass; its peak ≈ 940 N = 1.27 BW
    doc = a.to_dict()
    flags = plausibility_flags(stance_percent=doc["spatiotemporal"]["stance_percent"],
                               grf_peak_n_per_kg={s: g.get("peak_n_per_kg") for s, g in doc["grf"].items()},
                               mass_kg=75.3, stance_range=[55.9, 68.7])
    assert flags == []
