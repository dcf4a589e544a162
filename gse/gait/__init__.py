"""Gait analysis: events, cycles normalised to 0–100 %, spatiotemporal parameters and symmetry.

    from gse.gait import analyze
    result = analyze(recording, subject_mass_kg=72.5)
    result.to_dict()                        # the /trials/{id}/analysis document
    result.cycles["grf_vertical"]["left"]   # a CycleBand (mean ± SD over cycles)

Everything is SI inside (rad, rad/s, N, N·m); degrees appear only in ``to_dict`` documents.
"""

from gse.gait._analysis import (HIP_SI_LIMIT_PERCENT, KNEE_SI_LIMIT_PERCENT, MEAN_SI_DEFINITION, GaitAnalysis,
                                analyze, suitable_for_robot)
from gse.gait._cycles import PERCENT, QUANTITIES, CycleBand, GaitCycle, cycle_band, gait_cycles, normalise_cycles
from gse.gait._events import detect_events, marker_label
from gse.gait._kinematics import marker_joint_angles
from gse.gait._reference import (Reference, ReferenceBand, compare_with_reference, curve_residuals, default_reference, dimensionless_speed,
                                 leg_length_from_height, pool_bands, reference_summary, reference_symmetry, published_reference, published_references, speed_class,
                                 spatiotemporal_ranges)
from gse.gait._planes import (GRF_COMPONENTS, PLANE_ANGLES, PLANE_QUANTITIES, PLANE_SOURCES, PLANES, SEGMENTS,
                              grf_component_bands, mean_toe_off_percent, plane_band, plane_signal)
from gse.gait._plausibility import implied_body_mass, plausibility_flags
from gse.gait._smoothing import smooth
from gse.gait._symmetry import DEFAULT_SUMMARY, SymmetryResult, si_undefined_reason, symmetry_index
from gse.gait._verdict import Verdict, bypass_verdict, capture_verdict, run_verdict, study_verdict

__all__ = [
    "GRF_COMPONENTS", "PLANE_ANGLES", "PLANE_QUANTITIES", "PLANE_SOURCES", "PLANES", "SEGMENTS", "grf_component_bands", "mean_toe_off_percent",
    "plane_band", "plane_signal",
    "CycleBand", "DEFAULT_SUMMARY", "GaitAnalysis", "GaitCycle", "HIP_SI_LIMIT_PERCENT", "KNEE_SI_LIMIT_PERCENT",
    "MEAN_SI_DEFINITION", "PERCENT", "QUANTITIES", "Reference", "ReferenceBand", "SymmetryResult",
    "compare_with_reference", "reference_summary", "reference_symmetry", "implied_body_mass", "plausibility_flags", "curve_residuals", "default_reference", "dimensionless_speed", "pool_bands", "published_reference",
    "published_references", "speed_class", "spatiotemporal_ranges", "leg_length_from_height", "analyze", "cycle_band", "detect_events",
    "gait_cycles", "marker_joint_angles", "marker_label", "normalise_cycles", "si_undefined_reason", "smooth", "suitable_for_robot",
    "symmetry_index", "Verdict", "bypass_verdict", "capture_verdict", "run_verdict", "study_verdict",
]
