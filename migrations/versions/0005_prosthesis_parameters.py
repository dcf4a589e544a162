"""bring every prosthesis row's simulation parameters up to date with the typed schema

Revision ID: 0005
Revises: 0004
Create Date: 2026-12-18

Adds to each row the parameters its component requires and it lacks (a catalogue product gets its
own catalogue values, a lab's own prosthesis the component's defaults); values a lab set are kept.
Seeding does the same on every start, so a later parameter reaches existing labs too.
"""
from alembic import op
import sqlalchemy as sa


revision = '0005'
down_revision = '0004'
branch_labels = None
depends_on = None


def upgrade() -> None:
    from backend.services.prosthesis_params import completed

    table = sa.table("prostheses", sa.column("id", sa.Integer), sa.column("slug", sa.String),
                     sa.column("component", sa.String), sa.column("sim", sa.JSON))
    bind = op.get_bind()
    rows = [tuple(r) for r in bind.execute(sa.select(table.c.id, table.c.slug, table.c.component, table.c.sim))]
    for ident, sim, _keys in completed(rows):
        bind.execute(table.update().where(table.c.id == ident).values(sim=sim))


def downgrade() -> None:
    pass  # the added parameters are valid values; nothing to take back
