"""The domain rules the dashboard used to copy, kept once in the core: suitability, the study's
reductions and leg sizing."""

from __future__ import annotations

import math

import pytest


def test_the_suitability_rule():
    from gse.gait import HIP_SI_LIMIT_PERCENT, KNEE_SI_LIMIT_PERCENT, suitable_for_robot

    assert suitable_for_robot(HIP_SI_LIMIT_PERCENT - 0.1, KNEE_SI_LIMIT_PERCENT) is True
    assert suitable_for_robot(HIP_SI_LIMIT_PERCENT, 1.0) is False  # hip: strictly below
    assert suitable_for_robot(1.0, KNEE_SI_LIMIT_PERCENT + 0.1) is False  # knee: at most
    assert suitable_for_robot(None, 1.0) is None and suitable_for_robot(1.0, math.nan) is None


def _run(controller, pos, vel, per_stride=None, **kw):
    r = {"prosthesis": "otto-7e7", "speed_mps": 1.0, "controller": controller,
         "tracking": {"position_rmse_m": dict(zip("xyz", pos)), "velocity_rmse_mps": dict(zip("xyz", vel))}, **kw}
    if per_stride:
        r["per_stride"] = per_stride
    return r


def test_reductions_with_and_without_per_stride_errors():
    from gse.sim import reduction_rows

    base, ann = _run("position", (2.0, 4.0, 1.0), (1.0, 1.0, 1.0)), _run("ann", (1.0, 1.0, 1.0), (0.5, 0.75, 1.0))
    (row,) = reduction_rows([base, ann])
    assert row["position_percent"] == pytest.approx({"x": 50.0, "y": 75.0, "z": 0.0})
    assert row["velocity_percent"] == pytest.approx({"x": 50.0, "y": 25.0, "z": 0.0})
    assert row["p_value"] is None and row["n_strides"] is None
    strides = lambda v: {"position_rmse_m": {a: [v, v * 1.1, v * 0.9, v] for a in "xyz"},  # noqa: E731
                         "velocity_rmse_mps": {a: [v, v, v * 1.2, v] for a in "xyz"}}
    (row,) = reduction_rows([{**base, "per_stride": strides(2.0)}, {**ann, "per_stride": strides(1.0)}])
    assert row["n_strides"] == 4 and 0.0 <= row["p_value"] <= 1.0
    # an OSL run driven by models is its own arm
    osl = [_run(c, (1.0, 1.0, 1.0), (1.0, 1.0, 1.0), models={"equilibrium": 1, "impedance": 2}) for c in ("ann", "position")]
    assert len(reduction_rows([base, ann, *osl])) == 2
    assert reduction_rows([ann]) == []


def test_leg_sizing_is_the_simulators_rule():
    from gse.robot import PTSR
    from gse.sim import SIM_ASSUMPTIONS, column_height_m, sized_leg_length_m

    robot = PTSR()
    assert sized_leg_length_m(0.95, 0.02, robot) == pytest.approx(0.95 + 0.02 - robot.sensor_thickness_m)
    assert sized_leg_length_m(0.3) is None and sized_leg_length_m(1.5) is None
    preload = SIM_ASSUMPTIONS["preload_m"]["value"]
    length = sized_leg_length_m(0.95, robot=robot)
    # the straight leg's sole on the belt with the flange at home, or the flange at the pelvis height
    assert column_height_m(robot, length, preload_m=preload) == pytest.approx(
        column_height_m(robot, length, preload_m=preload, flange_home_z_m=0.95 - preload))
