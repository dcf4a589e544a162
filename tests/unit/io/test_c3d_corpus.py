"""The real C3D corpus (../shared/data/c3d beside the checkout, 30 files from many labs and eras):
every file reads, or is refused with a reason a lab engineer understands, and the verdict per file
is asserted here. Walking trials with plates have their plate contacts within one analog sample of
the 20 N crossings computed from the plate directly (ezc3d's own force-platform module), and their
vertical force peaks within 3 % of it.

``docs/formats.md`` carries the table of supported systems generated from these verdicts
(``GSE_WRITE_FORMATS_TABLE=1 pytest tests/unit/io/test_c3d_corpus.py`` rewrites it); a test fails
when the committed table and the verdicts part.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np
import pytest

from gse.io import read
from gse.io._check import check_file

ROOT = Path(__file__).resolve().parents[3]


def find_corpus() -> Path | None:
    candidates = [Path(os.environ["GSE_TEST_C3D_DATA"])] if os.environ.get("GSE_TEST_C3D_DATA") else []
    candidates += [p / "shared" / "data" / "c3d" for p in ROOT.parents]
    candidates.append(Path("/work/shared/data/c3d"))
    for c in candidates:
        if (c / "README.md").is_file() and any(c.glob("*.c3d")):
            return c
    return None


CORPUS = find_corpus()
pytestmark = pytest.mark.skipif(CORPUS is None, reason="the real C3D corpus (shared/data/c3d beside the checkout, "
                                                       "or GSE_TEST_C3D_DATA) is not on this machine")

# file → (system, what is expected). "refused": a reason pattern; else plates loaded / plates,
# file events (all with a side), lab frame (vertical, forward), and cycles (">0" or a no-cycle pattern).
EXPECTED = {
    "btk_1123x01EMG.c3d": dict(system="EMG only (no points)", plates=(0, 0), events=0, frame=("+z", "+x"),
                               cycles="no complete gait cycle"),
    "btk_ADemo1_pc_float.c3d": dict(system="PC float, 1 type-3 plate, ADC units", plates=(1, 1), events=0,
                                    frame=("+z", "-x"), cycles=">0"),
    "btk_Analysis.c3d": dict(system="DEC, model outputs only, events", plates=(0, 0), events=6,
                             frame=("+z", "+x"), cycles=">0"),
    "btk_Empty.c3d": dict(system="zero bytes", refused="the file is empty"),
    "btk_FunctionalWalk.c3d": dict(system="Vicon Workstation 120 Hz, unsigned analogs in V", plates=(3, 3),
                                   events=11, frame=("+z", "+x"), cycles=">0"),
    "btk_PiG_Calibration-FlatFoot-Full.c3d": dict(system="Vicon PiG static", plates=(2, 2), events=0,
                                                  frame=("+z", "+x"), cycles="not an overground walk"),
    "btk_PiG_Motion-FlatFoot-Full.c3d": dict(system="Vicon PiG walk", plates=(2, 2), events=12,
                                             frame=("+z", "+x"), cycles=">0"),
    "btk_PiG_Motion3_FF.c3d": dict(system="Vicon PiG walk, 3 plates", plates=(3, 3), events=12,
                                   frame=("+z", "+y"), cycles=">0"),
    "btk_Res16bits.c3d": dict(system="6 type-4 plates, 16-bit analogs, repeated labels", plates=(4, 6), events=0,
                              frame=("+z", "+x"), cycles="no complete gait cycle"),
    "btk_badParameterOffset.c3d": dict(system="broken parameter section", refused="the parameter section is corrupt"),
    "c3dorg_sample01_Eb015pi.c3d": dict(system="Intel integer, walks along +Y, units nt", plates=(2, 2), events=0,
                                        frame=("+z", "+y"), cycles=">0"),
    "c3dorg_sample01_Eb015si.c3d": dict(system="SGI/MIPS big-endian (own parser)", plates=(2, 2), events=0,
                                        frame=("+z", "+y"), cycles=">0"),
    "c3dorg_sample01_Eb015vr.c3d": dict(system="DEC (VAX) real", plates=(2, 2), events=0, frame=("+z", "+y"),
                                        cycles=">0"),
    "c3dorg_sample02_DEC_INT.c3d": dict(system="DEC integer", plates=(2, 2), events=0, frame=("+z", "+y"),
                                        cycles="no complete gait cycle"),
    "c3dorg_sample02_pc_real.c3d": dict(system="PC real", plates=(2, 2), events=0, frame=("+z", "+y"),
                                        cycles="no complete gait cycle"),
    "c3dorg_sample09_PlugInC3D.c3d": dict(system="Vicon PiG 60 Hz", plates=(2, 2), events=8, frame=("+z", "+x"),
                                          cycles=">0"),
    "c3dorg_sample10_TYPE-2.c3d": dict(system="type-2 plate", plates=(1, 1), events=0, frame=("+z", "+x"),
                                       cycles="no complete gait cycle"),
    "c3dorg_sample10_TYPE-4.c3d": dict(system="type-4 plate (calibration matrix)", plates=(1, 1), events=0,
                                       frame=("+z", "+x"), cycles="no complete gait cycle"),
    "c3dorg_sample10_type-2a.c3d": dict(system="type-2 plates, repeated labels", plates=(2, 2), events=0,
                                        frame=("+z", "+x"), cycles=">0"),
    "c3dorg_sample13_Dance.c3d": dict(system="dance, float ANALOG:OFFSET (own parser)", plates=(0, 0), events=0,
                                      frame=("+z", "+y"), cycles="no complete gait cycle"),
    "c3dorg_sample15_FP1.c3d": dict(system="type-3 plate, units 'mete', no screen axes", plates=(1, 1), events=0,
                                    frame=("+z", "+x"), cycles="no complete gait cycle"),
    "c3dorg_sample18_bad_parameter_section.c3d": dict(system="broken parameter section",
                                                      refused=r"the parameter section is corrupt \(a link points "
                                                              r"backwards\)"),
    "c3dorg_sample21.c3d": dict(system="jumps, 2 type-4 plates", plates=(2, 2), events=0, frame=("+z", "+x"),
                                cycles="no complete gait cycle"),
    "c3dorg_sample24_MotionMonitor.c3d": dict(system="Motion Monitor, Y-up", plates=(1, 1), events=0,
                                              frame=("+y", "+x"), cycles="not an overground walk"),
    "ezc3d_FP_Type1.c3d": dict(system="type-1 plates, Y-up (3 of 4 with unusable corners)", plates=(0, 1), events=0,
                               frame=("+y", "+x"), cycles="no complete gait cycle"),
    "ezc3d_FP_Type3.c3d": dict(system="Kistler type-3, 2 frames", plates=(1, 2), events=0, frame=("+z", "-x"),
                               cycles="no complete gait cycle"),
    "ezc3d_Kistler.c3d": dict(system="Kistler, no points, header rate 0", plates=(2, 2), events=0,
                              frame=("+y", "-z"), cycles="no complete gait cycle"),
    "ezc3d_Optotrak.c3d": dict(system="Optotrak, header frame count wrong", plates=(0, 0), events=0,
                               frame=("+z", "+x"), cycles="no complete gait cycle"),
    "ezc3d_Vicon.c3d": dict(system="Vicon markers only", plates=(0, 0), events=0, frame=("+z", "+x"),
                            cycles="no complete gait cycle"),
    "ezc3d_read_NOTworking2.c3d": dict(system="25 Hz markers", plates=(0, 0), events=0, frame=("+z", "+x"),
                                       cycles="no complete gait cycle"),
}

_VERDICTS: dict[str, dict] = {}


def verdict(name: str) -> dict:
    if name not in _VERDICTS:
        _VERDICTS[name] = check_file(CORPUS / name)
    return _VERDICTS[name]


def test_every_file_of_the_corpus_has_an_expected_verdict():
    assert sorted(p.name for p in CORPUS.glob("*.c3d")) == sorted(EXPECTED)


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_verdict(name):
    want, got = EXPECTED[name], verdict(name)
    if "refused" in want:
        assert not got["ok"] and got["status"] == 422
        assert re.search(want["refused"], got["reason"]), got["reason"]
        return
    assert got["ok"], got.get("reason")
    assert (got["plates_loaded"], got["plates"]) == want["plates"]
    assert len(got["file_events"]) == want["events"]
    # sides from the contexts or the labels, every one
    assert all(e["side"] in ("left", "right") for e in got["file_events"])
    assert (got["lab_frame"]["vertical"], got["lab_frame"]["forward"]) == want["frame"]
    if want["cycles"] == ">0":
        assert sum(got["cycles"].values()) > 0 and got["no_cycle_reason"] is None
        assert "plate" in got["events_by_source"] or "file" in got["events_by_source"]
    else:
        assert got["cycles"] == {"left": 0, "right": 0}
        assert want["cycles"] in got["no_cycle_reason"]


def _crossings(fz: np.ndarray, rate: float, level: float = 20.0) -> tuple[np.ndarray, np.ndarray]:
    on = fz > level
    d = np.diff(on.astype(np.int8))
    i = np.flatnonzero(d != 0)
    t = (i + (level - fz[i]) / (fz[i + 1] - fz[i])) / rate
    return t[d[i] == 1], t[d[i] == -1]


WALKS_WITH_PLATES = [n for n, w in EXPECTED.items() if w.get("cycles") == ">0" and w.get("plates", (0,))[0] > 0
                     and "own parser" not in w["system"]]


@pytest.mark.parametrize("name", WALKS_WITH_PLATES)
def test_plate_contacts_match_the_plate_itself(name):
    """Each plate event against the plate's vertical force as ezc3d computes it (its own
    force-platform module), zeroed by the offset the reader states, crossed at 20 N."""
    import ezc3d

    rec = read(CORPUS / name)
    got = verdict(name)
    c = ezc3d.c3d(str(CORPUS / name), extract_forceplat_data=True)
    up = rec.meta["lab_frame"]["vertical"]
    axis, sign = "xyz".index(up[1]), (1.0 if up[0] == "+" else -1.0)
    used = [pc for pc in got["plate_contacts"] if pc["used"]]
    assert used, "a walking trial with loaded plates has plate events"
    for plate in rec.meta["force_plates"]:
        ours = rec.stream(plate["stream"])
        rate = ours.rate_hz
        ref = np.nan_to_num(sign * c["data"]["platform"][plate["plate"] - 1]["force"][axis])
        if np.median(ref[np.abs(ref) > 50.0]) < 0:
            ref = -ref
        unloaded = ours.channel("fz") < 5.0
        ref = min((ref - plate["zero_n"], ref + plate["zero_n"]), key=lambda r: abs(np.median(r[unloaded])))
        peak = float(np.max(ref))
        if peak > 200.0:
            assert float(np.max(ours.channel("fz"))) == pytest.approx(peak, rel=0.03)
        strikes, offs = _crossings(ref, rate)
        for pc in (pc for pc in used if pc["plate"] == plate["stream"]):
            assert np.min(np.abs(strikes - pc["heel_strike_s"])) <= 1.0 / rate + 1e-4
            assert np.min(np.abs(offs - pc["toe_off_s"])) <= 1.0 / rate + 1e-4


def test_file_events_are_in_the_first_sample_time_base_and_near_the_plates():
    got = verdict("btk_FunctionalWalk.c3d")
    rec = read(CORPUS / "btk_FunctionalWalk.c3d")
    assert rec.meta["capture_start_s"] == pytest.approx(479 / 120.0)
    duration = got["duration_s"]
    assert all(0.0 <= e["time_s"] <= duration for e in got["file_events"])
    from gse.gait import analyze

    offsets = analyze(rec).file_event_offsets
    plate = [o for o in offsets if o["detected_source"] == "plate"]
    assert plate and all(abs(o["offset_ms"]) < 100.0 for o in plate)


# --- the supported-systems table in docs/formats.md ------------------------------------------------

BEGIN, END = "<!-- c3d-corpus-table:begin -->", "<!-- c3d-corpus-table:end -->"


def corpus_table() -> str:
    rows = ["| file | system / quirk | verdict |", "|---|---|---|"]
    for name in sorted(EXPECTED):
        v, want = verdict(name), EXPECTED[name]
        if not v["ok"]:
            text = f"refused ({v['status']}): {v['reason']}"
        else:
            cyc = v["cycles"]
            text = (f"reads; plates {v['plates_loaded']}/{v['plates']} loaded; {len(v['file_events'])} file events; "
                    f"up {v['lab_frame']['vertical']}, forward {v['lab_frame']['forward']}; "
                    + (f"cycles R {cyc['right']} L {cyc['left']} (events: "
                       + ", ".join(f"{k} {n}" for k, n in sorted(v["events_by_source"].items())) + ")"
                       if not v["no_cycle_reason"] else "no gait cycle"))
        rows.append(f"| `{name}` | {want['system']} | {text.replace('|', '/')} |")
    return "\n".join(rows)


def test_docs_formats_table_is_the_corpus_verdicts():
    doc = ROOT / "docs" / "formats.md"
    text = doc.read_text()
    table = corpus_table()
    if os.environ.get("GSE_WRITE_FORMATS_TABLE") == "1":
        head, rest = text.split(BEGIN, 1)
        _, tail = rest.split(END, 1)
        doc.write_text(f"{head}{BEGIN}\n{table}\n{END}{tail}")
        text = doc.read_text()
    assert f"{BEGIN}\n{table}\n{END}" in text, ("docs/formats.md's corpus table differs from the verdicts; "
                                                 "rerun with GSE_WRITE_FORMATS_TABLE=1")
