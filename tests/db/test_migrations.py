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
