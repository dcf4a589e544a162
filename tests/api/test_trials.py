"""Trials: multipart upload of real and generated files, byte-exact originals, streams export,
analysis by a real worker, and every bad input leaving neither row nor file."""

from __future__ import annotations

import hashlib
import io
import json

import pyarrow.parquet as pq
import pytest
from sqlalchemy import func, select

from backend.db.models import Trial, TrialFile
from backend.db.session import session_scope
from tests.conftest import wait_job
from tests.gait_data import GAIT_DATA as SHARED_DATA, needs_gait_data

GAIT2354 = ("opensim_gait2354_subject01_walk1.trc", "opensim_gait2354_subject01_walk1_grf.mot")


@pytest.fixture(scope="module")
def h1_c3d(tmp_path_factory) -> bytes:
    from gse.io import write_c3d
    from gse.synth import demo_subject, synth_walk

    path = tmp_path_factory.mktemp("c3d") / "H1_1.0mps.c3d"
    write_c3d(synth_walk(demo_subject("H1"), 1.0, 12.0, seed=3), path)
    return path.read_bytes()


def _subject_id(client, users, code="H1") -> int:
    return client.get(f"/api/v1/subjects?code={code}", headers=users.h("viewer")).json()["items"][0]["id"]


def _upload(client, users, files, role="clinician", **fields):
    data = {"subject_id": str(fields.pop("subject_id", _subject_id(client, users)))}
    data.update({k: str(v) for k, v in fields.items()})
    return client.post("/api/v1/trials", data=data, files=[("file", f) for f in files], headers=users.h(role))


def _store_files(lab) -> list[str]:
    from backend.storage import get_store

    return [k for k in get_store().list_keys() if not k.startswith("_health")]


def _nothing_stored(lab) -> None:
    with session_scope() as db:
        assert db.scalar(select(func.count()).select_from(Trial)) == 0
        assert db.scalar(select(func.count()).select_from(TrialFile)) == 0
    assert _store_files(lab) == []


def test_c3d_upload_keeps_the_original_byte_exact(client, users, lab, h1_c3d):
    r = _upload(client, users, [("H1_1.0mps.c3d", h1_c3d, "application/octet-stream")], speed_mps=1.0,
                prosthesis="otto-7e7", notes="treadmill")
    assert r.status_code == 201, r.text
    t = r.json()
    assert t["source"] == "capture" and t["speed_mps"] == 1.0 and t["prosthesis"] == "otto-7e7"
    assert t["files"] == [{"name": "H1_1.0mps.c3d", "sha256": hashlib.sha256(h1_c3d).hexdigest(), "size": len(h1_c3d)}]
    streams = {s["name"]: s for s in t["streams"]}
    assert streams["grf_left"]["rate_hz"] == 1000 and streams["grf_left"]["units"] == "N"
    assert streams["markers"]["units"] == "m" and streams["pelvis_position"]["frame"] == "lab"
    assert t["analysis_job_id"] is not None
    got = client.get(f"/api/v1/trials/{t['id']}/files/H1_1.0mps.c3d", headers=users.h("viewer"))
    assert got.status_code == 200 and got.content == h1_c3d
    assert got.headers["x-content-sha256"] == hashlib.sha256(h1_c3d).hexdigest()


@needs_gait_data
def test_trc_with_its_mot_is_one_trial(client, users, lab):
    files = [(name, (SHARED_DATA / name).read_bytes(), "text/plain") for name in GAIT2354]
    r = _upload(client, users, files)
    assert r.status_code == 201, r.text
    t = r.json()
    assert [f["name"] for f in t["files"]] == list(GAIT2354)
    names = {s["name"] for s in t["streams"]}
    assert {"markers", "grf_right", "grf_left"} <= names
    for name in GAIT2354:
        body = client.get(f"/api/v1/trials/{t['id']}/files/{name}", headers=users.h("viewer")).content
        assert body == (SHARED_DATA / name).read_bytes()


def test_streams_export_as_csv_json_and_parquet(client, users, lab, h1_c3d):
    t = _upload(client, users, [("h1.c3d", h1_c3d, "application/octet-stream")]).json()
    h = users.h("viewer")
    j = client.get(f"/api/v1/trials/{t['id']}/streams/grf_left?format=json", headers=h).json()
    assert j["rate_hz"] == 1000 and j["units"] == "N" and set(j["data"]) == {"fx", "fy", "fz"}
    assert len(j["time_s"]) == len(j["data"]["fz"]) == 12000
    assert max(j["data"]["fz"]) > 72.5 * 9.81  # a loaded foot carries about body weight
    csv = client.get(f"/api/v1/trials/{t['id']}/streams/grf_left?format=csv", headers=h).text.splitlines()
    assert csv[1] == "time_s,fx,fy,fz" and len(csv) == 12000 + 2
    pq_bytes = client.get(f"/api/v1/trials/{t['id']}/streams/grf_left?format=parquet", headers=h).content
    table = pq.read_table(io.BytesIO(pq_bytes))
    assert table.column_names == ["fx", "fy", "fz"] and table.num_rows == 12000
    assert client.get(f"/api/v1/trials/{t['id']}/streams/nope", headers=h).status_code == 404
    assert client.get(f"/api/v1/trials/{t['id']}/streams/grf_left?format=xls", headers=h).status_code == 422


def test_analysis_is_served_once_the_worker_is_done(client, users, lab, h1_c3d, worker):
    t = _upload(client, users, [("h1.c3d", h1_c3d, "application/octet-stream")]).json()
    h = users.h("viewer")
    first = client.get(f"/api/v1/trials/{t['id']}/analysis", headers=h)
    assert first.status_code in (200, 202)
    assert wait_job(client, h, t["analysis_job_id"])["status"] == "succeeded"
    doc = client.get(f"/api/v1/trials/{t['id']}/analysis", headers=h).json()
    assert set(doc) >= {"events", "cycles", "spatiotemporal", "symmetry", "suitable", "suitability"}
    assert doc["cycles"]["left"] >= 8 and doc["cycles"]["right"] >= 8
    assert doc["suitable"] is True  # H1 is able-bodied
    ev = doc["events"][0]
    # INTERFACE.md (real files): analysis events add "source"
    assert set(ev) == {"side", "heel_strike_s", "toe_off_s", "source"} and ev["side"] in ("left", "right")
    assert ev["source"] == "plate"
    st = doc["spatiotemporal"]
    assert 55 < st["stance_percent"]["left"] < 70 and 80 < st["cadence_steps_per_min"] < 130
    params = {s["parameter"] for s in doc["symmetry"]}
    assert {"hip_angle", "knee_angle", "grf_vertical"} <= params
    cyc = client.get(f"/api/v1/trials/{t['id']}/cycles?stream=grf_vertical&side=left", headers=h).json()
    assert cyc["percent"] == list(range(101)) and len(cyc["mean"]) == len(cyc["sd"]) == 101
    assert cyc["units"] == "N" and cyc["n"] == doc["cycles"]["left"]
    assert 1.0 * 72.5 * 9.81 < max(cyc["mean"]) < 1.35 * 72.5 * 9.81
    hip = client.get(f"/api/v1/trials/{t['id']}/cycles?stream=hip_angle&side=right", headers=h).json()
    assert hip["units"] == "deg"
    assert client.get(f"/api/v1/trials/{t['id']}/cycles?stream=nope&side=left", headers=h).status_code == 404


def test_an_amputee_capture_is_not_suitable(client, users, lab, worker, tmp_path):
    from gse.io import write_c3d
    from gse.synth import demo_subject, synth_walk

    path = tmp_path / "HD.c3d"
    write_c3d(synth_walk(demo_subject("HD"), 1.0, 15.0, seed=5), path)
    t = _upload(client, users, [("HD.c3d", path.read_bytes(), "application/octet-stream")],
                subject_id=_subject_id(client, users, "HD")).json()
    h = users.h("viewer")
    wait_job(client, h, t["analysis_job_id"])
    doc = client.get(f"/api/v1/trials/{t['id']}/analysis", headers=h).json()
    assert doc["suitable"] is False
    assert doc["suitability"]["hip_angle_si_percent"] >= 20 or doc["suitability"]["knee_angle_si_percent"] > 15


def test_list_filters(client, users, lab, h1_c3d):
    _upload(client, users, [("a.c3d", h1_c3d, "application/octet-stream")], speed_mps=1.0, prosthesis="otto-7e7")
    _upload(client, users, [("b.c3d", h1_c3d, "application/octet-stream")], speed_mps=0.5)
    h = users.h("viewer")
    assert client.get("/api/v1/trials", headers=h).json()["total"] == 2
    assert client.get("/api/v1/trials?prosthesis=otto-7e7", headers=h).json()["total"] == 1
    assert client.get("/api/v1/trials?speed_mps=0.5", headers=h).json()["total"] == 1
    assert client.get("/api/v1/trials?source=simulated", headers=h).json()["total"] == 0
    assert client.get("/api/v1/trials?source=robot", headers=h).status_code == 422
    assert client.get("/api/v1/trials?prosthesis=%27%20OR%201%3D1--", headers=h).json()["total"] == 0


@pytest.mark.parametrize("case", ["unknown-format", "truncated-c3d", "empty", "garbage-trc", "no-file"])
def test_bad_files_are_refused_and_nothing_is_stored(client, users, lab, h1_c3d, case):
    files = {
        "unknown-format": [("notes.docx", b"PK\x03\x04 not a gait file", "application/octet-stream")],
        "truncated-c3d": [("cut.c3d", h1_c3d[: len(h1_c3d) // 3], "application/octet-stream")],
        "empty": [("empty.c3d", b"", "application/octet-stream")],
        "garbage-trc": [("bad.trc", b"PathFileType\t4\t(X/Y/Z)\tbad.trc\nnonsense\n", "text/plain")],
        "no-file": [],
    }[case]
    r = _upload(client, users, files)
    expected = {"unknown-format": 415}.get(case, 422)
    assert r.status_code == expected, r.text
    assert r.headers["content-type"].startswith("application/problem+json")
    if files:
        assert files[0][0].split(".")[0] in r.json()["detail"] or case == "empty" or case == "unknown-format"
    _nothing_stored(lab)


def test_bad_fields_are_refused(client, users, lab, h1_c3d):
    f = [("h1.c3d", h1_c3d, "application/octet-stream")]
    assert _upload(client, users, f, subject_id=99999).status_code == 422
    assert _upload(client, users, f, prosthesis="no-such-hdp").status_code == 422
    assert _upload(client, users, f, speed_mps=-1).status_code == 422
    assert _upload(client, users, f, role="viewer").status_code == 403
    _nothing_stored(lab)


def test_path_traversal_in_file_names_is_neutralised(client, users, lab, h1_c3d):
    r = _upload(client, users, [("../../etc/passwd.c3d", h1_c3d, "application/octet-stream")])
    assert r.status_code == 201
    assert r.json()["files"][0]["name"] == "passwd.c3d"
    assert all(k.startswith("trials/") for k in _store_files(lab))


def test_over_the_upload_limit_is_413(client, users, lab, h1_c3d, monkeypatch):
    from backend.settings import reset_settings_cache

    monkeypatch.setenv("GSE_UPLOAD_LIMIT_MB", "0.5")
    reset_settings_cache()
    r = _upload(client, users, [("big.c3d", h1_c3d, "application/octet-stream")])
    assert r.status_code == 413
    _nothing_stored(lab)


def test_unknown_trial_ids_are_404(client, users):
    h = users.h("viewer")
    for path in ("/api/v1/trials/999", "/api/v1/trials/999/analysis", "/api/v1/trials/999/files/x.c3d",
                 "/api/v1/trials/999/streams/grf_left", "/api/v1/trials/999/cycles"):
        assert client.get(path, headers=h).status_code == 404, path


def test_downloads_are_audited(client, users, lab, h1_c3d):
    t = _upload(client, users, [("h1.c3d", h1_c3d, "application/octet-stream")]).json()
    client.get(f"/api/v1/trials/{t['id']}/files/h1.c3d", headers=users.h("viewer"))
    events = client.get("/api/v1/audit?action=export", headers=users.h("admin")).json()["items"]
    assert events and events[0]["actor"] == "viewer@test.lab" and events[0]["entity"] == "trial_file"


def test_deleting_a_subject_removes_its_trials_and_files(client, users, lab, h1_c3d):
    sid = _subject_id(client, users, "H2")
    _upload(client, users, [("h2.c3d", h1_c3d, "application/octet-stream")], subject_id=sid)
    assert _store_files(lab)
    assert client.delete(f"/api/v1/subjects/{sid}", headers=users.h("admin")).status_code == 204
    _nothing_stored(lab)
    json.dumps(client.get("/api/v1/trials", headers=users.h("viewer")).json())


def test_a_file_that_crashes_the_c3d_library_costs_only_its_upload(client, users, lab, tmp_path):
    """One flipped parameter byte makes ezc3d segfault; the upload gets a 422, the API lives on."""
    import subprocess
    import sys

    from gse.io import write_c3d
    from gse.synth import demo_subject, synth_walk

    good = tmp_path / "good.c3d"
    write_c3d(synth_walk(demo_subject("HD"), 1.0, 10.0, seed=0), good)
    data = bytearray(good.read_bytes())
    data[1143] = 239
    bad = tmp_path / "bad.c3d"
    bad.write_bytes(bytes(data))
    bare = subprocess.run([sys.executable, "-c", f"import ezc3d; ezc3d.c3d({str(bad)!r})"], capture_output=True,
                          timeout=60)
    assert bare.returncode < 0, "premise: this file crashes ezc3d itself (update the mutation if ezc3d changed)"

    r = _upload(client, users, [("bad.c3d", bytes(data), "application/octet-stream")])
    assert r.status_code == 422 and "bad.c3d" in r.json()["detail"]
    _nothing_stored(lab)
    ok = _upload(client, users, [("good.c3d", good.read_bytes(), "application/octet-stream")])
    assert ok.status_code == 201
