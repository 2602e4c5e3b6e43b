"""orthogonality results; sweep status

Revision ID: 0002
Revises: 0001
Create Date: 2026-12-20 10:00:00
"""
from alembic import op
import sqlalchemy as sa


revision = '0002'
down_revision = '0001'
branch_labels = None
depends_on = None


def upgrade() -> None:
    # Existing sweeps were all imported whole, hence "complete".
    with op.batch_alter_table('sweeps', schema=None) as batch_op:
        batch_op.add_column(sa.Column('status', sa.String(length=20), nullable=False, server_default='complete'))

    op.create_table('orthogonality_results',
    sa.Column('id', sa.Integer(), nullable=False),
    sa.Column('sweep_id', sa.Integer(), nullable=False),
    sa.Column('job_id', sa.String(length=36), nullable=True),
    sa.Column('method', sa.String(length=20), nullable=False),
    sa.Column('threshold_deg', sa.Float(), nullable=False),
    sa.Column('params', sa.JSON(), nullable=False),
    sa.Column('result', sa.JSON(), nullable=False),
    sa.Column('software_version', sa.String(length=40), nullable=False),
    sa.Column('created_at', sa.DateTime(timezone=True), nullable=False),
    sa.ForeignKeyConstraint(['job_id'], ['jobs.id'], ),
    sa.ForeignKeyConstraint(['sweep_id'], ['sweeps.id'], ),
    sa.PrimaryKeyConstraint('id')
    )
    with op.batch_alter_table('orthogonality_results', schema=None) as batch_op:
        batch_op.create_index(batch_op.f('ix_orthogonality_results_sweep_id'), ['sweep_id'], unique=False)


def downgrade() -> None:
    with op.batch_alter_table('orthogonality_results', schema=None) as batch_op:
        batch_op.drop_index(batch_op.f('ix_orthogonality_results_sweep_id'))

    op.drop_table('orthogonality_results')
    with op.batch_alter_table('sweeps', schema=None) as batch_op:
        batch_op.drop_column('status')
