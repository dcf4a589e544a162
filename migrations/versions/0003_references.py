"""a lab's frozen gait references

Revision ID: 0003
Revises: 0001
Create Date: 2026-12-18
"""
from alembic import op
import sqlalchemy as sa
import backend.db.models


revision = '0003'
down_revision = '0001'
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table('gait_references',
    sa.Column('id', sa.Integer(), nullable=False),
    sa.Column('name', sa.String(length=200), nullable=False),
    sa.Column('version', sa.Integer(), nullable=False),
    sa.Column('population', sa.Text(), nullable=False),
    sa.Column('speed_class', sa.String(length=32), nullable=True),
    sa.Column('speed_mps', sa.Float(), nullable=True),
    sa.Column('trial_ids', sa.JSON(), nullable=False),
    sa.Column('contributions', sa.JSON(), nullable=False),
    sa.Column('spatiotemporal', sa.JSON(), nullable=False),
    sa.Column('notes', sa.Text(), nullable=False),
    sa.Column('created_by', sa.Integer(), nullable=True),
    sa.Column('created_at', backend.db.models.UTCDateTime(timezone=True), nullable=False),
    sa.ForeignKeyConstraint(['created_by'], ['users.id'], ondelete='SET NULL'),
    sa.PrimaryKeyConstraint('id'),
    sa.UniqueConstraint('name', 'version')
    )


def downgrade() -> None:
    op.drop_table('gait_references')
