"""An overground capture (a walkway with plates, not a treadmill) of one and a half strides still
drives a simulation (issue 11): the progression is removed, the one whole stride is replayed
cyclically with its seam blended, and the result says how many strides it came from. The capture
is a real lab file (BTK's FunctionalWalk, Vicon, 3 plates) cut to 1.8 s."""

from __future__ import annotations

import numpy as np
import pytest

from gse.io import read
from gse.recording import Recording, Stream
from gse.sim import PelvicTrajectory, simulate
from gse.sim._trajectory import replay
from tests.unit.io.test_c3d_corpus import CORPUS

pytestmark = pytest.mark.skipif(CORPUS is None, reason="the real C3D corpus (shared/data/c3d) is not on this machine")


def cut(rec: Recording, start_s: float, end_s: float) -> Recording:
    out = Recording(meta={k: v for k, v in rec.meta.items() if k != "file_events"}, notes=list(rec.notes))
    for s in rec.streams.values():
        keep = (s.time >= start_s) & (s.time < end_s)
        out.add(Stream(s.name, s.data[keep], s.channels, s.rate_hz, s.units, s.frame, 0.0))
    return out


@pytest.fixture(scope="module")
def one_and_a_half():
    rec = cut(read(CORPUS / "btk_FunctionalWalk.c3d"), 0.9, 2.7)
    pelvis = rec.stream("pelvis_position")
    assert np.ptp(pelvis.channel("x")) > 1.5  # it walks overground: the pelvis travels along x
    return rec


def test_the_whole_stride_is_found_and_replayed_with_a_continuous_seam(one_and_a_half):
    traj = PelvicTrajectory.from_recording(one_and_a_half)
    assert len(traj.heel_strikes_s) == 2  # one whole left stride, on a plate
    rp = replay(traj, 10.0)
    assert rp.loop["strides_in_capture"] == 1 and rp.loop["strides_per_loop"] == 1
    assert rp.loop["period_s"] == pytest.approx(traj.heel_strikes_s[1] - traj.heel_strikes_s[0])
    step = np.abs(np.diff(rp.rel_m, axis=0)).max(axis=0)
    assert step.max() < 2e-3  # no jump at the seams (1 ms samples)
    assert np.ptp(rp.rel_m[:, 0]) < 0.2  # progression removed


def test_it_drives_a_simulation(one_and_a_half):
    run = simulate(one_and_a_half, "otto-7e7", 1.0, "position", 8.0, 1, 60.0)
    assert run.metrics["replay"]["strides_in_capture"] == 1
    assert run.metrics["n_strides"] >= 3
