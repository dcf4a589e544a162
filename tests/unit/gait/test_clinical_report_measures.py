"""What the clinical gait report needs from the science core, on files nobody here made: step width and
double support from events and markers, the planes a file carries (and none it lacks), the GRF's three
components over the strides the plates measured, and the published ranges and bands they are read against.

Files: BTKData's Vicon Plug-in Gait walk (shared/data/c3d) and OpenSim's gait2354 walk (shared/data/gait)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gse.gait import analyze, default_reference, published_reference, spatiotemporal_ranges
from gse.gait import PLANE_QUANTITIES, grf_component_bands, mean_toe_off_percent, plane_band, plane_signal
from gse.io import read

DATA = Path(__file__).resolve().parents[4] / "shared" / "data"
if not DATA.exists():
    DATA = Path("/work/shared/data")
PIG = DATA / "c3d" / "btk_PiG_Motion-FlatFoot-Full.c3d"
OPENSIM = [DATA / "gait" / f"opensim_gait2354_subject01_walk1{s}" for s in (".trc", "_ik.mot", "_grf.mot")]


@pytest.fixture(scope="module")
def pig():
    if not PIG.exists():
        pytest.skip(f"{PIG} is absent (shared/data/c3d)")
    rec = read(PIG)
    return rec, analyze(rec)


def test_step_width_and_double_support_of_a_real_walk(pig):
    rec, a = pig
    st = a.spatiotemporal
    # step width: heel to heel across the walking direction, an adult's 5–14 cm (GAITRite normals)
    assert 0.04 < st["step_width_m"] < 0.15, st["step_width_m"]
    # double support of a cycle = its stance minus the other foot's swing (single support), per side
    ds, stance = st["double_support_percent"], st["stance_percent"]
    for side, other in (("left", "right"), ("right", "left")):
        assert ds[side] == pytest.approx(stance[side] - (100.0 - stance[other]), abs=3.0), (side, ds, stance)
        assert 15.0 < ds[side] < 35.0
    # step lengths add up to a stride, which the pelvis travels in one stride
    steps = st["step_length_m"]
    assert steps["left"] + steps["right"] == pytest.approx(st["pelvis_excursion_m"]["anteroposterior"], rel=0.1)
    # the toe-off line sits at the stance share
    assert mean_toe_off_percent(a.events) == pytest.approx(stance)


def test_the_plug_in_gait_outputs_give_all_three_planes(pig):
    rec, a = pig
    assert rec.has("model_angles")
    for q in PLANE_QUANTITIES:
        for side in ("left", "right"):
            band, source = plane_band(rec, a.events, q, side)
            assert source == "model_angles" and band.n >= 1, (q, side)
            assert np.nanmax(np.abs(band.mean)) < np.radians(80)
    # the model's sagittal knee agrees with the analysis' knee from the markers in range (within 8 deg)
    model_knee, _ = plane_band(rec, a.events, "knee_angle", "right")
    marker_knee = a.cycles["knee_angle"]["right"]
    assert np.ptp(model_knee.mean) == pytest.approx(np.ptp(marker_knee.mean), abs=np.radians(8))


def test_pelvis_angles_from_the_markers_follow_the_files_plug_in_gait_pelvis(pig):
    """With the model outputs set aside, the pelvis pose from the four pelvic markers, turned into each
    side's Plug-in Gait convention, follows LPelvisAngles/RPelvisAngles: the signs are right."""
    rec, _a = pig
    model = rec.streams["model_angles"]
    without = type(rec)({k: v for k, v in rec.streams.items() if k != "model_angles"}, rec.events, rec.meta, rec.notes)
    for side in ("left", "right"):
        for q in ("pelvis_tilt", "pelvis_obliquity", "pelvis_rotation"):
            t, v, _u, source = plane_signal(without, q, side)
            assert source == "pelvis_orientation"
            m = model.channel(f"{q}_{side[0]}")
            ok = np.isfinite(m) & np.isfinite(v)
            assert np.corrcoef(m[ok], v[ok])[0, 1] > 0.95, (side, q)
            assert abs(np.mean(m[ok] - v[ok])) < np.radians(1.0), (side, q)


def test_a_plane_the_file_lacks_is_not_invented():
    if not all(p.exists() for p in OPENSIM):
        pytest.skip("the OpenSim gait2354 files are absent (shared/data/gait)")
    rec = read(OPENSIM)
    assert plane_signal(rec, "hip_adduction", "right")[3] == "joint_angles"  # inverse kinematics has it
    assert plane_signal(rec, "pelvis_obliquity", "left")[3] == "pelvis_orientation"
    for q in ("knee_adduction", "knee_rotation", "ankle_inversion", "foot_progression"):  # gait2354 has none
        assert plane_signal(rec, q, "right") is None, q


def test_grf_components_over_the_strides_the_plates_measured(pig):
    rec, a = pig
    mass = rec.meta["subject_mass_kg"]
    for side in ("left", "right"):
        bands = grf_component_bands(rec, a.events, side)
        assert set(bands) == {"grf_anteroposterior", "grf_mediolateral", "grf_vertical"}
        vertical = bands["grf_vertical"]
        assert vertical.n == 1  # one stance per foot on a plate; the other strides are off the plates
        assert 0.9 < np.nanmax(vertical.mean) / (9.81 * mass) < 1.3  # a walking loading peak, in body weights
        ap = bands["grf_anteroposterior"].mean
        assert np.nanmin(ap[:20]) < 0 < np.nanmax(ap[30:60])  # braking after heel strike, then propulsion
        assert np.nanmax(np.abs(bands["grf_mediolateral"].mean)) < 0.15 * 9.81 * mass
    # the analysis' own vertical band leaves the unmeasured strides out too
    assert a.cycles["grf_vertical"]["left"].n == 1
    assert 0.9 < a.grf["left"]["peak_n"] / (9.81 * mass) < 1.3  # not averaged with the strides' zeros


def test_reference_ranges_and_bands_for_the_new_rows_and_planes():
    normal = spatiotemporal_ranges(pace="Normal")
    assert normal["step_width_m"] == pytest.approx([0.054, 0.137])
    assert normal["double_support_percent"] == pytest.approx([18.9, 31.0])
    assert normal["step_length_m"][0] < normal["step_length_m"][1]
    assert default_reference(1.2).spatiotemporal["step_width_m"] is not None
    schwartz = published_reference("schwartz2008-free")
    for q in ("pelvis_obliquity", "pelvis_rotation", "hip_adduction", "hip_rotation", "knee_adduction",
              "knee_rotation", "foot_progression"):
        assert q in schwartz.bands, q
    assert "ankle_inversion" not in schwartz.bands  # held as zeros in the source: not a band
    assert "ankle_inversion" in published_reference("cgm23-adult").bands
