"""Each writer is the inverse of its reader: write → read gives back the same numbers."""

import numpy as np
import pytest
from io_samples import loaded, only, walking

import gse.io as gio
from gse.recording import GaitEvent, Stream


def assert_stream_equal(a: Stream, b: Stream, rtol=1e-10, atol=1e-10, rows=None):
    assert b.rate_hz == pytest.approx(a.rate_hz, rel=1e-12)
    assert b.t0_s == pytest.approx(a.t0_s, abs=1e-9)
    assert b.units == a.units and b.n_samples == a.n_samples
    for ch in a.channels:
        x, y = a.channel(ch), b.channel(ch)
        if rows is not None:
            x, y = x[rows], y[rows]
        np.testing.assert_allclose(y, x, rtol=rtol, atol=atol, err_msg=f"{a.name}.{ch}")


def assert_events_equal(a, b, atol=1e-9):
    key = lambda e: (e.side, e.heel_strike_s if e.heel_strike_s is not None else -1.0)  # noqa: E731
    a, b = sorted(a, key=key), sorted(b, key=key)
    assert [e.side for e in b] == [e.side for e in a]
    for x, y in zip(a, b):
        for t0, t1 in ((x.heel_strike_s, y.heel_strike_s), (x.toe_off_s, y.toe_off_s)):
            assert (t0 is None) == (t1 is None)
            if t0 is not None:
                assert t1 == pytest.approx(t0, abs=atol)


@pytest.fixture(scope="module")
def rec():
    return walking()


def test_trc_round_trip_keeps_markers_and_occlusions(rec, tmp_path):
    r = only(rec, "markers")
    data = r.stream("markers").data.copy()
    data[50:90, 0:3] = np.nan  # RASI occluded 0.4 s: stays missing
    r.add(Stream("markers", data, r.stream("markers").channels, 100.0, "m"))
    gio.write_trc(r, tmp_path / "walk.trc")
    back = gio.read_trc(tmp_path / "walk.trc")
    m = back.stream("markers")
    assert np.isnan(m.data[50:90, 0:3]).all() and np.isfinite(m.data[:, 3:]).all()
    good = np.isfinite(data[:, 0])
    assert_stream_equal(r.stream("markers"), m, rows=good)
    assert any("gaps longer than 0.1 s left missing: RASI_x 0.500-0.890 s" in n for n in back.notes)


def test_mot_ground_reaction_round_trip(rec, tmp_path):
    gio.write_mot(rec, tmp_path / "walk_grf.mot")
    back = gio.read_mot(tmp_path / "walk_grf.mot")
    for side in ("right", "left"):
        assert_stream_equal(rec.stream(f"grf_{side}"), back.stream(f"grf_{side}"), atol=1e-9)
        assert_stream_equal(rec.stream(f"grf_moment_{side}"), back.stream(f"grf_moment_{side}"), atol=1e-9)
        assert_stream_equal(rec.stream(f"cop_{side}"), back.stream(f"cop_{side}"), rows=loaded(rec, side))
    header = (tmp_path / "walk_grf.mot").read_text().splitlines()[6]
    assert header.split("\t")[1:4] == ["ground_force_r_vx", "ground_force_r_vy", "ground_force_r_vz"]


def test_mot_coordinates_and_moments_round_trip(rec, tmp_path):
    gio.write_mot(rec, tmp_path / "walk_ik.mot", kind="ik")
    gio.write_mot(rec, tmp_path / "walk_id.mot", kind="id")
    back = gio.read([tmp_path / "walk_ik.mot", tmp_path / "walk_id.mot"])
    for name in ("joint_angles", "pelvis_orientation", "pelvis_position", "joint_moments"):
        assert_stream_equal(rec.stream(name), back.stream(name), atol=1e-9)
    ik = back.stream("ik")  # the file's own convention, only degrees → rad
    np.testing.assert_allclose(ik.channel("knee_angle_l"), -rec.stream("joint_angles").channel("knee_flexion_l"),
                               atol=1e-9)
    text = (tmp_path / "walk_ik.mot").read_text()
    assert "inDegrees=yes" in text


def test_csv_round_trip_all_streams_rates_meta_events(rec, tmp_path):
    gio.write_csv(rec, tmp_path / "walk.csv")
    back = gio.read(tmp_path / "walk.csv")
    assert set(back.streams) == set(rec.streams)
    for name, s in rec.streams.items():
        rows = loaded(rec, name[4:]) if name.startswith("cop_") else None
        assert_stream_equal(s, back.stream(name), rtol=0, atol=0, rows=rows)
        assert back.stream(name).frame == s.frame
    assert back.meta["subject_mass_kg"] == 72.5 and back.meta["speed_mps"] == 1.2
    assert_events_equal(rec.events, back.events, atol=0)


def test_csv_written_by_hand_with_other_units(tmp_path):
    path = tmp_path / "lab.csv"
    rows = ["time_s,grf_right.fx,grf_right.fy,grf_right.fz,joint_angles.knee_flexion_r", "s,N,N,kN,deg"]
    rows += [f"{i / 100:.2f},1.0,2.0,{0.7 + 0.001 * i},{10 + i}" for i in range(50)]
    path.write_text("\n".join(rows) + "\n")
    rec = gio.read(path)
    assert rec.stream("grf_right").channel("fz")[0] == pytest.approx(700.0)
    assert rec.stream("joint_angles").channel("knee_flexion_r")[1] == pytest.approx(np.radians(11))
    assert rec.stream("joint_angles").frame == "joint" and rec.stream("grf_right").rate_hz == 100.0
    assert "grf_right: kN → N" in rec.notes and "joint_angles: deg → rad" in rec.notes


def test_c3d_round_trip_markers_plates_emg_events(rec, tmp_path):
    r = only(rec, "markers", "grf_right", "cop_right", "grf_moment_right", "grf_left", "cop_left",
             "grf_moment_left", "emg")
    gio.write_c3d(r, tmp_path / "walk.c3d")
    back = gio.read(tmp_path / "walk.c3d")
    # C3D stores 32-bit floats
    assert_stream_equal(r.stream("markers"), back.stream("markers"), rtol=1e-6, atol=1e-6)
    assert_stream_equal(r.stream("emg"), back.stream("emg"), rtol=1e-6, atol=1e-12)
    for side in ("right", "left"):
        assert_stream_equal(r.stream(f"grf_{side}"), back.stream(f"grf_{side}"), rtol=1e-6, atol=1e-4)
        assert_stream_equal(r.stream(f"cop_{side}"), back.stream(f"cop_{side}"), rtol=0, atol=1e-6,
                            rows=loaded(r, side))
        assert_stream_equal(r.stream(f"grf_moment_{side}"), back.stream(f"grf_moment_{side}"), rtol=0, atol=1e-4)
    assert [p["side"] for p in back.meta["force_plates"]] == ["right", "left"]
    assert back.meta["subject_mass_kg"] == pytest.approx(72.5)
    assert_events_equal(r.events, back.events, atol=1e-6)


def test_c3d_plates_agree_with_ezc3d_force_platform_module(rec, tmp_path):
    import ezc3d

    r = only(rec, "markers", "grf_right", "cop_right", "grf_moment_right", "grf_left", "cop_left")
    gio.write_c3d(r, tmp_path / "walk.c3d")
    ours = gio.read_c3d(tmp_path / "walk.c3d")
    theirs = ezc3d.c3d(str(tmp_path / "walk.c3d"), extract_forceplat_data=True)["data"]["platform"]
    for k, side in enumerate(("right", "left")):
        pf = theirs[k]
        assert (pf["unit_force"], pf["unit_moment"], pf["unit_position"]) == ("N", "Nmm", "mm")
        np.testing.assert_allclose(ours.stream(f"grf_{side}").data, pf["force"].T, atol=1e-9)
        rows = loaded(r, side)
        np.testing.assert_allclose(ours.stream(f"cop_{side}").data[rows], pf["center_of_pressure"].T[rows] / 1000,
                                   atol=1e-9)
        np.testing.assert_allclose(ours.stream(f"grf_moment_{side}").data[rows], pf["Tz"].T[rows] / 1000, atol=1e-9)


def test_c3d_analog_only_and_shifted_start(tmp_path):
    r = only(walking(duration_s=1.0), "grf_right", "grf_left", "emg")
    for name in list(r.streams):
        s = r.stream(name)
        r.add(Stream(name, s.data, s.channels, s.rate_hz, s.units, s.frame, t0_s=0.25))
    gio.write_c3d(r, tmp_path / "analog.c3d")
    back = gio.read_c3d(tmp_path / "analog.c3d")
    assert "markers" not in back.streams
    # INTERFACE.md: times are seconds from the file's first sample; the capture clock's start is kept
    assert back.stream("emg").t0_s == 0.0 and back.meta["capture_start_s"] == pytest.approx(0.25)
    shifted = r.stream("grf_left")
    shifted = Stream(shifted.name, shifted.data, shifted.channels, shifted.rate_hz, shifted.units, shifted.frame)
    assert_stream_equal(shifted, back.stream("grf_left"), rtol=1e-6, atol=1e-4)


def test_read_dispatches_on_content_not_name(rec, tmp_path):
    gio.write_trc(only(rec, "markers"), tmp_path / "markers.trc")
    (tmp_path / "markers.txt").write_bytes((tmp_path / "markers.trc").read_bytes())
    assert gio.detect_format(tmp_path / "markers.txt") == "trc"
    assert gio.read(tmp_path / "markers.txt").stream("markers").n_samples == 300


def test_pelvis_pose_added_when_markers_are_read(rec, tmp_path):
    gio.write_trc(only(rec, "markers"), tmp_path / "m.trc")
    back = gio.read(tmp_path / "m.trc")
    pos = back.stream("pelvis_position")
    np.testing.assert_allclose(pos.channel("y"), 0.0, atol=1e-9)  # symmetric markers
    np.testing.assert_allclose(back.stream("pelvis_orientation").channel("rotation"), 0.0, atol=1e-9)


def test_events_become_stances_in_order():
    from gse.io._c3d import stances

    got = stances([("left", "off", 0.2), ("left", "strike", 0.6), ("left", "off", 1.3), ("left", "strike", 1.7)])
    assert got == [GaitEvent("left", None, 0.2), GaitEvent("left", 0.6, 1.3), GaitEvent("left", 1.7, None)]
