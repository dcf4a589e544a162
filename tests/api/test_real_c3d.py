"""Real lab C3D files through the API (issue 11): a Y-up/+Y-walking/Vicon capture uploads, carries
its lab_frame and file_events, and its analysis (by a real worker) finds the plate contacts; a
broken file's 422 gives the reason `gse check` gives."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import wait_job
from tests.unit.io.test_c3d_corpus import CORPUS

pytestmark = pytest.mark.skipif(CORPUS is None, reason="the real C3D corpus (shared/data/c3d) is not on this machine")
ROOT = Path(__file__).resolve().parents[2]


def _subject_id(client, users) -> int:
    return client.get("/api/v1/subjects?code=H1", headers=users.h("viewer")).json()["items"][0]["id"]


def _upload(client, users, name: str):
    data = {"subject_id": str(_subject_id(client, users))}
    return client.post("/api/v1/trials", data=data, files=[("file", (name, (CORPUS / name).read_bytes(),
                                                                        "application/octet-stream"))],
                       headers=users.h("clinician"))


def test_vicon_walk_with_plates_and_events(client, users, worker):
    r = _upload(client, users, "btk_FunctionalWalk.c3d")
    assert r.status_code == 201, r.text
    t = r.json()
    assert t["lab_frame"]["vertical"] == "+z" and t["lab_frame"]["forward"] == "+x"
    assert len(t["file_events"]) == 11 and {e["side"] for e in t["file_events"]} == {"left", "right"}
    assert set(t["file_events"][0]) == {"label", "side", "time_s"}
    h = users.h("viewer")
    assert wait_job(client, h, t["analysis_job_id"], timeout=120)["status"] == "succeeded"
    doc = client.get(f"/api/v1/trials/{t['id']}/analysis", headers=h).json()
    assert doc["cycles"]["left"] >= 1 and doc["cycles"]["right"] >= 1
    sources = {e["source"] for e in doc["events"]}
    assert "plate" in sources and sources <= {"plate", "kinematics", "file"}
    assert sum(1 for c in doc["plate_contacts"] if c["used"]) == 3


def test_static_trial_is_analysed_with_zero_cycles(client, users, worker):
    r = _upload(client, users, "btk_PiG_Calibration-FlatFoot-Full.c3d")
    assert r.status_code == 201, r.text
    t = r.json()
    h = users.h("viewer")
    assert wait_job(client, h, t["analysis_job_id"], timeout=120)["status"] == "succeeded"
    res = client.get(f"/api/v1/trials/{t['id']}/analysis", headers=h)
    assert res.status_code == 200
    doc = res.json()
    assert doc["cycles"] == {"left": 0, "right": 0} and "no complete gait cycle" in doc["no_cycle_reason"]


def test_the_upload_422_and_gse_check_give_the_same_reason(client, users):
    name = "c3dorg_sample18_bad_parameter_section.c3d"
    r = _upload(client, users, name)
    assert r.status_code == 422
    check = subprocess.run([sys.executable, "-m", "backend.cli", "check", "--json", str(CORPUS / name)],
                           cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert check.returncode == 1
    reason = json.loads(check.stdout)[0]["reason"]
    assert reason.startswith("the parameter section is corrupt")
    assert r.json()["detail"].endswith(reason) and name in r.json()["detail"]
