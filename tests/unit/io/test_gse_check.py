"""`gse check PATH… [--json]` (INTERFACE.md) on real files: one verdict per file, exit 0 when
every file reads and 1 otherwise, and the same reason an upload's 422 gives."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from gse.errors import GaitDataError
from gse.io import read
from gse.io._check import refusal_reason
from tests.unit.io.test_c3d_corpus import CORPUS

pytestmark = pytest.mark.skipif(CORPUS is None, reason="the real C3D corpus (shared/data/c3d) is not on this machine")
ROOT = Path(__file__).resolve().parents[3]


def gse(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "backend.cli", "check", *args], cwd=ROOT, capture_output=True,
                          text=True, timeout=300)


def test_check_reads_files_and_says_what_the_lab_will_make_of_them(tmp_path):
    for name in ("btk_FunctionalWalk.c3d", "c3dorg_sample24_MotionMonitor.c3d"):
        (tmp_path / name).write_bytes((CORPUS / name).read_bytes())
    r = gse(str(tmp_path))
    assert r.returncode == 0, r.stderr
    lines = r.stdout.strip().splitlines()
    assert len(lines) == 2
    walk = next(ln for ln in lines if ln.startswith("btk_FunctionalWalk.c3d"))
    assert "plates 3/3 loaded" in walk and "file events 11 (" in walk and "up +z, forward +x" in walk
    assert "cycles right 2 left 2" in walk
    mm = next(ln for ln in lines if ln.startswith("c3dorg_sample24"))
    assert "up +y" in mm and "no complete gait cycle" in mm


def test_check_json_and_exit_1_when_a_file_is_refused():
    names = ["btk_Empty.c3d", "c3dorg_sample01_Eb015si.c3d"]
    r = gse("--json", *[str(CORPUS / n) for n in names])
    assert r.returncode == 1
    docs = json.loads(r.stdout)
    assert [d["ok"] for d in docs] == [False, True]
    assert docs[0]["status"] == 422 and docs[0]["reason"] == "the file is empty"
    assert docs[1]["plates_loaded"] == 2 and docs[1]["lab_frame"]["forward"] == "+y"
    with pytest.raises(GaitDataError) as exc:
        read(CORPUS / "btk_Empty.c3d")
    assert refusal_reason(exc.value) == docs[0]["reason"]


def test_check_with_no_gait_file_is_a_usage_error(tmp_path):
    r = gse(str(tmp_path))
    assert r.returncode == 2 and "no gait files" in r.stderr
