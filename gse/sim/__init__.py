"""GSE test-run simulation: the PTSR replays a pelvic trajectory and drags a prosthetic leg on a treadmill.

A capture shorter than the run is replayed cyclically over whole strides. The closed loop (both
controllers, the plant's articulated-body dynamics, foot–belt contact, the sensor) runs compiled in
one fused loop (gse.sim._kernels); every modelling choice is in gse.sim._assumptions (MODELLING,
SIM_ASSUMPTIONS, and the realistic rig's parts RIG_PARTS) and stored with each run's metrics.
``rig="realistic"`` (default) adds the real rig's imperfections; ``rig="ideal"`` leaves them out.

    from gse.sim import PelvicTrajectory, simulate, study_tables
    traj = PelvicTrajectory.from_recording(capture)
    run = simulate(traj, prosthesis("otto-7e7"), 1.0, "ann", duration_s=25, seed=1, subject_mass_kg=72.5)
    run.metrics["tracking"]["position_rmse_m"]      # INTERFACE.md's `simulate` result (minus trial_id)
    run.recording                                   # streams to store as a `simulated` trial
"""

from gse.sim._assumptions import RIG_PARTS, RIGS, SIM_ASSUMPTIONS, RigModel, assumptions
from gse.sim._trajectory import JointReference, PelvicTrajectory, joint_reference
from gse.sim._run import (SimulationCancelled, SimulationRun, StepDisturbance, default_leg_length_m, simulate,
                          sized_leg_length_m, static_belt_load)
from gse.sim._plant import column_height_m
from gse.sim._metrics import ReferenceGait
from gse.sim._study import reduction_rows, study_tables
from gse.sim._uncertainty import draw_rig_overrides, uncertain_parameters

__all__ = ["JointReference", "PelvicTrajectory", "RIGS", "RIG_PARTS", "ReferenceGait", "RigModel", "SIM_ASSUMPTIONS",
           "SimulationCancelled", "SimulationRun", "StepDisturbance", "assumptions", "column_height_m", "default_leg_length_m",
           "draw_rig_overrides", "joint_reference", "reduction_rows", "simulate", "sized_leg_length_m", "static_belt_load", "study_tables",
           "uncertain_parameters"]

from gse.sim._evaluation import holm, paired_test, stride_curves, study_evaluation  # noqa: E402  (issue 13)

__all__ += ["holm", "paired_test", "stride_curves", "study_evaluation"]
