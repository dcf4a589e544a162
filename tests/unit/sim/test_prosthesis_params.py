"""The typed simulation parameters of a prosthesis (gse.prosthesis.params): every catalogue product
fits its component's schema; bad values and unknown names are refused, each named; a row missing a
parameter is completed without changing what it had."""

from __future__ import annotations

import pytest

from gse import catalogue
from gse.prosthesis.params import ParameterError, check_sim, complete_sim, schema


@pytest.mark.parametrize("product", catalogue.prostheses(), ids=lambda p: p["slug"])
def test_every_catalogue_product_fits_its_component_s_schema(product):
    checked = check_sim(product["component"], product["sim"])
    assert set(checked) == set(product["sim"])
    assert all(set(v) == {"value", "source"} for v in checked.values())


def test_units_and_ranges_follow_the_parameter_s_physics():
    hip = schema("hip")
    assert hip["hip_stiffness_nm_per_rad"].unit == "N·m/rad" and hip["hip_stiffness_nm_per_rad"].minimum == 0
    assert hip["hip_damping_flexion_nms_per_rad"].unit == "N·m·s/rad"
    assert hip["extension_stop_deg"].minimum == -180 and hip["build_height_m"].unit == "m"
    foot = schema("foot")
    assert foot["heel_x_m"].minimum < 0 < foot["toe_x_m"].maximum  # the heel lies behind the ankle axis
    assert foot["sole_points"].kind == "int" and foot["contact_stiffness_n_per_m1_5"].unit == "N/m^1.5"
    assert schema("knee")["knee_free"].kind == "bool"
    # a parameter only one product has is optional; the reference product's are required with its values
    assert hip["swing_trigger_deg"].default is None and hip["build_height_m"].default == 0.07
    assert "Otto 7E7" in hip["build_height_m"].default_source
    assert schema("ankle") == schema("foot")


def test_bad_values_and_unknown_names_are_each_named():
    with pytest.raises(ParameterError) as err:
        check_sim("hip", {"hip_stiffness_nm_per_rad": -5.0, "hip_stiffnes_nm_per_rad": 5.0,
                          "flexion_stop_deg": {"value": "a lot"}, "build_height_m": float("nan"),
                          "hip_rest_angle_deg": {"value": 0.0, "source": 3},
                          "proximal_mass_fraction": {"value": 1.5, "source": "ours"}})
    problems = dict(err.value.problems)
    assert "outside the possible range 0" in problems["hip_stiffness_nm_per_rad"]
    assert "not a parameter of a hip prosthesis" in problems["hip_stiffnes_nm_per_rad"]
    assert "must be a number" in problems["flexion_stop_deg"]
    assert "finite" in problems["build_height_m"]
    assert "source must be text" in problems["hip_rest_angle_deg"]
    assert "outside the possible range 0 to 1" in problems["proximal_mass_fraction"]
    with pytest.raises(ParameterError, match="whole number"):
        check_sim("foot", {"sole_points": 8.5})
    with pytest.raises(ParameterError, match="true or false"):
        check_sim("knee", {"knee_free": 1})
    # a foot parameter is not a hip's
    with pytest.raises(ParameterError, match="heel_x_m: not a parameter of a hip"):
        check_sim("hip", {"heel_x_m": -0.07})


def test_a_bare_value_is_kept_with_an_empty_source():
    assert check_sim("hip", {"hip_stiffness_nm_per_rad": 12}) == {"hip_stiffness_nm_per_rad": {"value": 12, "source": ""}}


def test_completing_adds_what_is_missing_and_keeps_what_is_set():
    mine = {"hip_stiffness_nm_per_rad": {"value": 5.5, "source": "our bench"}}
    done, added = complete_sim("hip", mine, catalogue.prosthesis("rcm-hdp"))
    assert done["hip_stiffness_nm_per_rad"] == mine["hip_stiffness_nm_per_rad"]
    assert "hip_stiffness_nm_per_rad" not in added
    rcm = catalogue.prosthesis("rcm-hdp")["sim"]
    assert done["swing_trigger_deg"] == rcm["swing_trigger_deg"]  # its own optional parameters, from its entry
    lab_hip, added = complete_sim("hip", {}, None)
    assert "swing_trigger_deg" not in lab_hip  # optional: not given to a hip that never had it
    assert set(added) == {k for k, p in schema("hip").items() if p.default is not None}
    check_sim("hip", lab_hip)  # what completing gives is valid
    assert complete_sim("hip", lab_hip, None)[1] == []  # and complete: nothing more to add
