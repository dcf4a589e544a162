"""The published normative bands, mapped onto our conventions, against real able-bodied captures.

Residuals measured (right cycle, capture mean minus band mean, deg):
- gait2354 (OpenSim IK, 0–79 % of the cycle the IK covers) vs schwartz2008-free: hip RMS 14.6 (offset −14.6,
  shape 1.4, r 0.997), knee RMS 5.0 (offset 1.8, shape 4.7, r 0.988), ankle RMS 7.6 (offset 4.7, shape 6.0,
  r 0.76).
- Rajagopal (angles from markers, full cycle) vs schwartz2008-free: hip RMS 15.6, knee 6.1, ankle 10.9.
The hip's constant offset is the pelvis definition: Plug-in Gait measures the thigh against the ASIS–PSIS
plane, tilted ≈ 12° anteriorly (its own pelvic-tilt band), our OpenSim pelvis ≈ 5° posteriorly.
"""

import numpy as np
import pytest

from gse.gait import analyze, detect_events, gait_cycles
from gse.gait._reference import (PERCENT, curve_residuals, default_reference, dimensionless_speed,
                                 pool_bands, published_reference, published_references, speed_class,
                                 spatiotemporal_ranges)
from gse.io import read

from tests.gait_data import GAIT_DATA as DATA, needs_gait_data

GAIT2354 = "opensim_gait2354_subject01_walk1"


def test_published_sets_and_their_layout():
    ids = {r.id for r in published_references()}
    assert {"schwartz2008-very-slow", "schwartz2008-slow", "schwartz2008-free", "schwartz2008-fast",
            "schwartz2008-very-fast", "cgm23-adult"} <= ids
    free = published_reference("schwartz2008-free")
    s = free.summary()
    assert set(s) >= {"id", "name", "source", "population", "speed_class", "quantities"}
    assert "CC BY-SA 4.0" in s["licence"]
    knee = free.bands["knee_angle"]
    assert knee.mean.shape == PERCENT.shape and knee.units == "deg"
    # the file's row at 70 %: [52.5467, 63.7963] -> mean ± SD
    assert knee.mean[70] == pytest.approx((52.5467 + 63.7963) / 2)
    assert knee.sd[70] == pytest.approx((63.7963 - 52.5467) / 2)
    # Plug-in Gait hip moment is extensor-positive in N·mm/kg; ours flexion-positive in N·m/kg
    hip_m = free.bands["hip_moment"]
    assert hip_m.units == "N·m/kg" and hip_m.mean[10] == pytest.approx(-(279.6 + 670.4) / 2000)
    # the ankle's plantarflexor moment peaks in late stance: negative (plantarflexion) in our convention
    assert free.bands["ankle_moment"].mean[45:52].max() < -1.0


def test_speed_classes_follow_dimensionless_speed():
    assert dimensionless_speed(1.0, 0.9) == pytest.approx(1.0 / np.sqrt(9.81 * 0.9))
    assert speed_class(0.5, 0.9) == "VerySlow"
    assert speed_class(1.0, 0.9) == "Slow"
    assert speed_class(1.3, 0.9) == "Free"
    assert speed_class(1.3, 0.5) == "Fast"  # the same speed is faster for a shorter leg
    assert speed_class(2.5, 0.9) == "VeryFast"
    assert default_reference(1.3, 0.9).id == "schwartz2008-free"
    assert default_reference(None).id == "schwartz2008-free"


def test_spatiotemporal_ranges_pick_the_pace_by_speed():
    normal = spatiotemporal_ranges(1.3)
    assert normal["pace"] == "Normal"
    lo, hi = normal["stance_percent"]
    assert 50 < lo < 60 < hi < 75  # stance ≈ 60 % of a healthy cycle
    slow = spatiotemporal_ranges(0.5)
    assert slow["pace"] == "Slow" and "pace_note" in slow


def test_pooled_band_equals_the_band_of_all_cycles():
    rng = np.random.default_rng(3)
    a, b = rng.normal(10, 2, (5, 101)), rng.normal(14, 3, (9, 101))
    doc = lambda c: {"q": {"mean": c.mean(0).tolist(), "sd": c.std(0, ddof=1).tolist(), "n": len(c), "units": "deg"}}  # noqa: E731
    pooled = pool_bands([doc(a), doc(b)])["q"]
    both = np.vstack([a, b])
    np.testing.assert_allclose(pooled.mean, both.mean(0))
    np.testing.assert_allclose(pooled.sd, both.std(0, ddof=1))
    assert pooled.n == 14


@needs_gait_data
def test_mapping_against_the_gait2354_capture():
    """OpenSim IK of a real able-bodied walk against Schwartz 2008 (free): same signs and shapes."""
    rec = read([DATA / f"{GAIT2354}.trc", DATA / f"{GAIT2354}_grf.mot", DATA / f"{GAIT2354}_ik.mot"])
    cycle = gait_cycles(detect_events(rec))["right"][0]
    ja = rec.stream("joint_angles")
    at = cycle.start_s + cycle.duration_s * PERCENT / 100.0
    covered = at <= ja.time[-1]  # the IK stops at 1.6 s, 79 % into the right cycle
    assert PERCENT[covered][-1] >= 75
    ref = published_reference("schwartz2008-free")
    curves = {}
    for q, ch in (("hip_angle", "hip_flexion_r"), ("knee_angle", "knee_flexion_r"), ("ankle_angle", "ankle_dorsiflexion_r")):
        c = np.full(PERCENT.size, np.nan)
        c[covered] = np.degrees(np.interp(at[covered], ja.time, ja.channel(ch)))
        curves[q] = c
        r = np.corrcoef(c[covered], ref.bands[q].mean[covered])[0, 1]
        assert r > (0.95 if q != "ankle_angle" else 0.7), (q, r)  # a flipped sign would correlate negatively
    res = curve_residuals(curves, ref, (0, PERCENT[covered][-1]))
    assert res["knee_angle"]["rms_difference"] < 6.0
    assert res["ankle_angle"]["rms_difference"] < 9.0
    # the hip is offset by the two pelvis definitions, by about their pelvic-tilt difference
    tilt = np.degrees(rec.stream("pelvis_orientation").channel("tilt")).mean()
    tilt_offset = tilt - ref.bands["pelvis_tilt"].mean.mean()
    assert res["hip_angle"]["mean_offset"] == pytest.approx(tilt_offset, abs=4.0)
    shape = np.std(curves["hip_angle"][covered] - ref.bands["hip_angle"].mean[covered])
    assert shape < 3.0


@needs_gait_data
def test_mapping_against_the_rajagopal_capture():
    rec = read([DATA / "rajagopal_motion_capture_walk.trc", DATA / "rajagopal_grf_walk.mot"])
    a = analyze(rec)
    ref = default_reference(a.spatiotemporal["speed_mps"], 0.9)
    assert ref.id == "schwartz2008-free"  # 1.22 m/s over a 0.9 m leg: v* = 0.41
    curves = {q: np.degrees(a.band(q, "right").mean) for q in ("hip_angle", "knee_angle", "ankle_angle")}
    for q, c in curves.items():
        # marker-derived (pelvis-plane) angles; the ankle from heel/toe markers is the noisiest (r 0.66)
        assert np.corrcoef(c, ref.bands[q].mean)[0, 1] > (0.9 if q != "ankle_angle" else 0.6), q
    res = curve_residuals(curves, ref)
    assert res["knee_angle"]["rms_difference"] < 8.0
    lo, hi = ref.spatiotemporal["stance_percent"]
    assert lo <= a.spatiotemporal["stance_percent"]["right"] <= hi + 1.0
