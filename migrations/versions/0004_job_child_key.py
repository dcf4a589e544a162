"""a child job's key in its parent's fan-out, unique per parent

Revision ID: 0004
Revises: 0003
Create Date: 2026-12-18
"""
from alembic import op
import sqlalchemy as sa


revision = '0004'
down_revision = '0003'
branch_labels = None
depends_on = None


def upgrade() -> None:
    with op.batch_alter_table('jobs') as batch:
        batch.add_column(sa.Column('child_key', sa.String(length=64), nullable=True))
        batch.create_unique_constraint('uq_jobs_parent_child_key', ['parent_id', 'child_key'])


def downgrade() -> None:
    with op.batch_alter_table('jobs') as batch:
        batch.drop_constraint('uq_jobs_parent_child_key', type_='unique')
        batch.drop_column('child_key')
