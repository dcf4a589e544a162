"""An overground capture of one and a half strides (a real walkway trial, BTK's FunctionalWalk,
cut to 1.8 s and written as C3D) drives a `simulate` job to success (issue 11), and the result
says how many strides the replayed loop came from."""

from __future__ import annotations

import pytest

from tests.conftest import wait_job
from tests.unit.io.test_c3d_corpus import CORPUS

pytestmark = pytest.mark.skipif(CORPUS is None, reason="the real C3D corpus (shared/data/c3d) is not on this machine")


@pytest.fixture
def lab_any(sqlite_lab):
    return sqlite_lab


def test_one_and_a_half_strides_overground_drive_a_simulate_job(client, users, tmp_path, worker):
    from gse.io import read, write_c3d
    from gse.recording import Recording
    from tests.unit.sim.test_overground import cut

    short = cut(read(CORPUS / "btk_FunctionalWalk.c3d"), 0.9, 2.7)
    markers_only = Recording({"markers": short.stream("markers")}, meta={"capture_start_s": 0.0})
    path = tmp_path / "walkway_1.5_strides.c3d"
    write_c3d(markers_only, path)
    sid = client.get("/api/v1/subjects?code=H1", headers=users.h("viewer")).json()["items"][0]["id"]
    r = client.post("/api/v1/trials", data={"subject_id": str(sid), "speed_mps": "1.0"},
                    files=[("file", (path.name, path.read_bytes(), "application/octet-stream"))],
                    headers=users.h("clinician"))
    assert r.status_code == 201, r.text
    trial = r.json()
    assert {"pelvis_position", "pelvis_orientation"} <= {s["name"] for s in trial["streams"]}
    job = client.post("/api/v1/jobs", json={"kind": "simulate", "params": {
        "subject": "H1", "trial": trial["id"], "prosthesis": "otto-7e7", "speed_mps": 1.0,
        "controller": "position", "duration_s": 8, "seed": 1}}, headers=users.h("clinician"))
    assert job.status_code == 201, job.text
    done = wait_job(client, users.h("viewer"), job.json()["id"], timeout=400)
    assert done["status"] == "succeeded", done["error"]
    assert done["result"]["replay"]["strides_in_capture"] == 1
    assert done["result"]["replay"]["strides_per_loop"] == 1
