"""Alembic migrations from empty, up and down, on SQLite and PostgreSQL."""

from sqlalchemy import inspect

from backend.db import migrate
from backend.db.models import Base
from backend.db.session import engine_for


def test_upgrade_creates_every_model_table_and_downgrade_removes_them(lab):
    tables = set(migrate.table_names(lab.database_url))
    assert set(Base.metadata.tables) <= tables
    from alembic.script import ScriptDirectory

    head = ScriptDirectory.from_config(migrate.alembic_config(lab.database_url)).get_current_head()
    assert migrate.current_revision(lab.database_url) == head

    migrate.downgrade(lab.database_url, "base")
    left = set(migrate.table_names(lab.database_url)) - {"alembic_version"}
    assert left == set()
    assert migrate.current_revision(lab.database_url) is None

    migrate.upgrade(lab.database_url)
    assert set(Base.metadata.tables) <= set(migrate.table_names(lab.database_url))


def test_schema_matches_the_models(lab):
    """Autogenerate against the migrated database finds nothing to do."""
    from alembic.autogenerate import compare_metadata
    from alembic.migration import MigrationContext

    with engine_for(lab.database_url).connect() as conn:
        diff = compare_metadata(MigrationContext.configure(conn, opts={"compare_type": False}), Base.metadata)
    assert diff == []


def test_upgrade_is_idempotent(lab):
    migrate.upgrade(lab.database_url)
    migrate.upgrade(lab.database_url)
    cols = {c["name"] for c in inspect(engine_for(lab.database_url)).get_columns("jobs")}
    assert {"attempt_token", "heartbeat_at", "cancel_requested", "idempotency_key"} <= cols


def test_migration_0005_brings_a_lab_s_prostheses_up_to_date_and_keeps_its_values(lab):
    """A lab on revision 0004 whose rows predate parameters of the model: after upgrade, a catalogue
    product has its own catalogue values for what it lacked, a lab's own hip the component's defaults,
    and every value the lab had set is as it was."""
    import sqlalchemy as sa

    from gse import catalogue
    from gse.prosthesis.params import schema

    migrate.downgrade(lab.database_url, "0004")
    eng = engine_for(lab.database_url)
    table = sa.table("prostheses", sa.column("id", sa.Integer), sa.column("slug", sa.String),
                     sa.column("name", sa.String), sa.column("component", sa.String), sa.column("sim", sa.JSON))
    with eng.begin() as conn:
        conn.execute(sa.delete(table))
        conn.execute(sa.text("INSERT INTO prostheses (slug, name, component, sim, manufacturer, source, created_at, "
                             "updated_at) VALUES (:slug, :name, :component, :sim, '', '', :t, :t)"),
                     [{"slug": "otto-7e7", "name": "Otto 7E7", "component": "hip", "t": "2026-01-01 00:00:00",
                       "sim": '{"hip_stiffness_nm_per_rad": {"value": 5.5, "source": "our bench test"}}'},
                      {"slug": "lab-hip", "name": "Our hip", "component": "hip", "t": "2026-01-01 00:00:00",
                       "sim": '{}'}])
    migrate.upgrade(lab.database_url)
    with eng.connect() as conn:
        rows = {r.slug: r.sim for r in conn.execute(sa.select(table.c.slug, table.c.sim))}
    rows = {k: (__import__("json").loads(v) if isinstance(v, str) else v) for k, v in rows.items()}
    product = catalogue.prosthesis("otto-7e7")["sim"]
    assert rows["otto-7e7"]["hip_stiffness_nm_per_rad"] == {"value": 5.5, "source": "our bench test"}
    assert rows["otto-7e7"]["build_height_m"] == product["build_height_m"]  # its own catalogue value
    required = {k for k, p in schema("hip").items() if p.default is not None}
    assert required <= set(rows["lab-hip"]) and required <= set(rows["otto-7e7"])
    assert rows["lab-hip"]["build_height_m"]["value"] == schema("hip")["build_height_m"].default
    assert "default of the component" in rows["lab-hip"]["build_height_m"]["source"]
