"""Pieces of the tolerant C3D reading (issue 11) that the corpus shows only in passing: event
labels and sides, repeated and prefixed labels, the lab frame of files walking along −x or +y,
and the own parser against ezc3d on the files both read."""

from __future__ import annotations

import numpy as np
import pytest

from gse.io import read
from gse.io._c3d import event_kind_side, tidy_labels
from gse.io._c3d_raw import parse
from tests.unit.io.test_c3d_corpus import CORPUS

needs_corpus = pytest.mark.skipif(CORPUS is None, reason="the real C3D corpus (shared/data/c3d) is not on this machine")


@pytest.mark.parametrize("label, context, want", [
    ("Foot Strike", "Left", ("strike", "left")), ("Foot Off", "Right", ("off", "right")),
    ("LHS", None, ("strike", "left")), ("RTO", "", ("off", "right")), ("Left Foot Strike", None, ("strike", "left")),
    ("R_FS", None, ("strike", "right")), ("Foot Off Right", None, ("off", "right")), ("Event", "General", (None, None)),
    ("Foot Strike", "General", ("strike", None)),
])
def test_event_labels_and_sides(label, context, want):
    assert event_kind_side(label, context) == want


def test_repeated_and_prefixed_labels_are_kept_apart_with_a_note():
    notes: list[str] = []
    assert tidy_labels(["Matt:LASI", "Matt:RKNE", "Matt:RKNE", "Matt:RKNE"], notes) == ["LASI", "RKNE", "RKNE_2",
                                                                                       "RKNE_3"]
    assert any("Matt:" in n for n in notes) and any("RKNE" in n for n in notes)


@needs_corpus
@pytest.mark.parametrize("name, forward", [("btk_ADemo1_pc_float.c3d", "-x"), ("c3dorg_sample01_Eb015pi.c3d", "+y"),
                                           ("btk_PiG_Motion3_FF.c3d", "+y")])
def test_walks_along_any_axis_end_walking_along_plus_x(name, forward):
    rec = read(CORPUS / name)
    assert rec.meta["lab_frame"]["forward"] == forward
    m = rec.stream("markers").data.reshape(rec.stream("markers").n_samples, -1, 3)
    with np.errstate(all="ignore"):
        c = np.nanmean(m, axis=1)
    ok = np.isfinite(c).all(axis=1)
    travel = c[ok][-1] - c[ok][0]
    assert travel[0] > 1.0 and abs(travel[1]) < 0.3 * travel[0]
    assert 0.3 < np.nanmedian(c[:, 2]) < 1.5  # z up: the body's centroid above the floor


@needs_corpus
@pytest.mark.parametrize("name", ["c3dorg_sample01_Eb015pi.c3d", "c3dorg_sample01_Eb015vr.c3d",
                                  "c3dorg_sample02_DEC_INT.c3d"])
def test_own_parser_matches_ezc3d(name):
    import ezc3d

    path = CORPUS / name
    mine, theirs = parse(path.read_bytes(), str(path)), ezc3d.c3d(str(path))
    np.testing.assert_allclose(mine["data"]["points"][:3], theirs["data"]["points"][:3], atol=1e-4, equal_nan=True)
    np.testing.assert_allclose(mine["data"]["analogs"], theirs["data"]["analogs"], atol=1e-4)


@needs_corpus
def test_big_endian_file_reads_as_its_intel_twin():
    intel, mips = read(CORPUS / "c3dorg_sample01_Eb015pi.c3d"), read(CORPUS / "c3dorg_sample01_Eb015si.c3d")
    for name in ("markers", "grf_plate1", "grf_plate2"):
        np.testing.assert_allclose(mips.stream(name).data, intel.stream(name).data, atol=1e-6, equal_nan=True)
    assert any("SGI/MIPS" in n for n in mips.notes)
