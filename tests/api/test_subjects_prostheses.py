"""Subjects and prostheses: CRUD, roles, bad input, pagination, Table II served exactly."""


TABLE_II = {
    "otto-7e7": ("Otto 7E7", 875, 130, "passive-spring", "single-axis", 100),
    "helix-3d": ("Helix3D", 990, 130, "passive-hydraulic", "polycentric", 100),
    "rcm-hdp": ("RCM HDP", 2460, 145, "active-motor", "single-axis", 120),
}


def test_table_ii_is_served_exactly_by_slug(client, users):
    for slug, (name, weight, rng, drive, mech, support) in TABLE_II.items():
        p = client.get(f"/api/v1/prostheses/{slug}", headers=users.h("viewer")).json()
        assert (p["name"], p["weight_g"], p["motion_range_deg"], p["drive"], p["mechanism"], p["max_support_kg"]) == \
            (name, weight, rng, drive, mech, support)
        assert p["component"] == "hip"
    slugs = [p["slug"] for p in client.get("/api/v1/prostheses", headers=users.h("viewer")).json()["items"]]
    assert set(slugs) >= {"otto-7e7", "helix-3d", "rcm-hdp", "ottobock-3r60", "ottobock-1c10", "osl-knee-ankle"}


def test_seeding_twice_changes_nothing(client, users):
    from backend.db.session import session_scope
    from backend.services.seed import seed_all

    with session_scope() as db:
        assert seed_all(db) == {"prostheses_added": 0, "prostheses_updated": 0, "subjects_added": 0}
    assert client.get("/api/v1/prostheses", headers=users.h("viewer")).json()["total"] == 6


def test_demo_subjects_are_table_iii(client, users):
    items = client.get("/api/v1/subjects", headers=users.h("viewer")).json()["items"]
    by_code = {s["code"]: s for s in items}
    assert (by_code["HD"]["age_years"], by_code["HD"]["height_cm"], by_code["HD"]["mass_kg"]) == (31, 175, 60)
    assert by_code["HD"]["amputation"] == "hip-disarticulation" and by_code["HD"]["group"] == "amputee"
    assert (by_code["H1"]["age_years"], by_code["H1"]["height_cm"], by_code["H1"]["mass_kg"]) == (26, 177, 72.5)
    assert (by_code["H2"]["age_years"], by_code["H2"]["height_cm"], by_code["H2"]["mass_kg"]) == (27, 176, 79)
    assert all("name" not in s for s in items)


def test_subject_crud_and_errors(client, users):
    h = users.h("clinician")
    r = client.post("/api/v1/subjects", json={"code": "P07", "group": "amputee", "amputation": "transfemoral",
                                              "amputated_side": "left", "sex": "F", "age_years": 44,
                                              "height_cm": 165, "mass_kg": 61.5, "consent": "2026-01-02"}, headers=h)
    assert r.status_code == 201, r.text
    sid = r.json()["id"]
    assert r.json()["consent"] == "2026-01-02"
    assert client.post("/api/v1/subjects", json={"code": "P07", "group": "amputee"}, headers=h).status_code == 409
    r = client.post("/api/v1/subjects", json={"code": "P08", "group": "amputee", "mass_kg": -3}, headers=h)
    assert r.status_code == 422 and r.json()["errors"][0]["loc"][-1] == "mass_kg"
    r = client.post("/api/v1/subjects", json={"code": "P09", "group": "amputee", "name": "Jane Doe"}, headers=h)
    assert r.status_code == 422 and "name" in r.json()["errors"][0]["loc"]
    assert client.patch(f"/api/v1/subjects/{sid}", json={"mass_kg": 63}, headers=h).json()["mass_kg"] == 63
    assert client.get("/api/v1/subjects/99999", headers=h).status_code == 404
    assert client.patch("/api/v1/subjects/99999", json={"mass_kg": 63}, headers=h).status_code == 404
    assert client.delete(f"/api/v1/subjects/{sid}", headers=h).status_code == 403
    assert client.delete(f"/api/v1/subjects/{sid}", headers=users.h("admin")).status_code == 204
    assert client.get(f"/api/v1/subjects/{sid}", headers=h).status_code == 404


def test_a_viewer_cannot_write(client, users):
    h = users.h("viewer")
    assert client.post("/api/v1/subjects", json={"code": "V1", "group": "able-bodied"}, headers=h).status_code == 403
    assert client.patch("/api/v1/prostheses/otto-7e7", json={"weight_g": 1}, headers=h).status_code == 403


def test_prosthesis_create_and_patch_need_researcher(client, users):
    body = {"slug": "test-knee", "name": "Test knee", "component": "knee", "weight_g": 1200}
    assert client.post("/api/v1/prostheses", json=body, headers=users.h("clinician")).status_code == 403
    assert client.post("/api/v1/prostheses", json=body, headers=users.h("researcher")).status_code == 201
    assert client.post("/api/v1/prostheses", json=body, headers=users.h("researcher")).status_code == 409
    r = client.patch("/api/v1/prostheses/test-knee",
                     json={"sim": {"flexion_damping_nms_per_rad": {"value": 1, "source": "lab"}}},
                     headers=users.h("researcher"))
    assert r.status_code == 200, r.text
    assert r.json()["sim"]["flexion_damping_nms_per_rad"] == {"value": 1, "source": "lab"}
    assert client.post("/api/v1/prostheses", json={**body, "slug": "Bad Slug"},
                       headers=users.h("researcher")).status_code == 422
    assert client.get("/api/v1/prostheses/nope", headers=users.h("viewer")).status_code == 404


def test_pagination_and_filters(client, users):
    h = users.h("clinician")
    for i in range(7):
        client.post("/api/v1/subjects", json={"code": f"Q{i}", "group": "able-bodied"}, headers=h)
    page = client.get("/api/v1/subjects?limit=4&offset=0", headers=h).json()
    assert (page["total"], page["limit"], page["offset"], len(page["items"])) == (10, 4, 0, 4)
    page2 = client.get("/api/v1/subjects?limit=4&offset=8", headers=h).json()
    assert len(page2["items"]) == 2
    assert client.get("/api/v1/subjects?limit=501", headers=h).status_code == 422
    amputees = client.get("/api/v1/subjects?group=amputee", headers=h).json()
    assert [s["code"] for s in amputees["items"]] == ["HD"]


def test_prosthesis_parameters_are_typed_per_component(client, users):
    """A new prosthesis gets its component's defaults (with their source) for what it is not given; a
    change that does not fit the schema is refused naming each key; the schema is published."""
    h = users.h("researcher")
    r = client.post("/api/v1/prostheses", headers=h, json={
        "slug": "lab-hip", "name": "Our hip", "component": "hip",
        "sim": {"hip_stiffness_nm_per_rad": {"value": 18.0, "source": "bench test 2026-11"}}})
    assert r.status_code == 201, r.text
    sim = r.json()["sim"]
    assert sim["hip_stiffness_nm_per_rad"] == {"value": 18.0, "source": "bench test 2026-11"}
    assert sim["build_height_m"]["value"] == 0.07 and "default of the component" in sim["build_height_m"]["source"]
    r = client.patch("/api/v1/prostheses/lab-hip", headers=h, json={"sim": {
        **sim, "hip_stiffness_nm_per_rad": {"value": -3, "source": "typo"}, "shank_length_m": {"value": 0.4}}})
    assert r.status_code == 422, r.text
    locs = {tuple(e["loc"]): e["msg"] for e in r.json()["errors"]}
    assert "outside the possible range" in locs[("body", "sim", "hip_stiffness_nm_per_rad")]
    assert "not a parameter of a hip prosthesis" in locs[("body", "sim", "shank_length_m")]
    assert client.get("/api/v1/prostheses/lab-hip", headers=h).json()["sim"] == sim  # nothing half-written
    # a component change must bring parameters that fit the new component
    r = client.patch("/api/v1/prostheses/lab-hip", headers=h, json={"component": "knee"})
    assert r.status_code == 422 and "not a parameter of a knee prosthesis" in r.text
    doc = client.get("/api/v1/prosthesis-parameters/foot", headers=users.h("viewer")).json()
    by_key = {p["key"]: p for p in doc["parameters"]}
    assert by_key["heel_x_m"]["unit"] == "m" and by_key["heel_x_m"]["minimum"] < 0
    assert by_key["sole_points"]["type"] == "int" and by_key["mass_kg"]["required"]
    assert client.get("/api/v1/prosthesis-parameters/wing", headers=users.h("viewer")).status_code == 422
