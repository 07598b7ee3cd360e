"""The first schema: runs, checks, metrics.

Revision ID: 0001
Revises:
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0001"
down_revision = None
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table(
        "runs",
        sa.Column("id", sa.String(36), primary_key=True),
        sa.Column("kind", sa.String(16), nullable=False),
        sa.Column("protocol", sa.String(64), nullable=False),
        sa.Column("status", sa.String(16), nullable=False),
        sa.Column("reason", sa.Text, nullable=False),
        sa.Column("start_time_ns", sa.BigInteger, nullable=False),
        sa.Column("duration_s", sa.Float),
        sa.Column("wall_s", sa.Float),
        sa.Column("dut_serial", sa.String(128)),
        sa.Column("dut_model", sa.String(128), nullable=False),
        sa.Column("operator", sa.String(128), nullable=False),
        sa.Column("bench_id", sa.String(128), nullable=False),
        sa.Column("backend", sa.String(32), nullable=False),
        sa.Column("host", sa.String(255), nullable=False),
        sa.Column("software_version", sa.String(64), nullable=False),
        sa.Column("config_sha256", sa.String(64), nullable=False),
        sa.Column("config_git_commit", sa.String(64)),
        sa.Column("config_git_dirty", sa.Boolean),
        sa.Column("seed", sa.Integer),
        sa.Column("clock", sa.String(16), nullable=False),
        sa.Column("run_dir", sa.Text, nullable=False),
        sa.Column("recording", sa.Text, nullable=False),
        sa.Column("summary_path", sa.Text),
        sa.Column("calibrations", sa.Text, nullable=False),
        sa.Column("record", sa.Text, nullable=False),
        sa.Column("indexed_at_ns", sa.BigInteger, nullable=False),
    )
    op.create_index("ix_runs_start", "runs", ["start_time_ns"])
    op.create_index("ix_runs_dut_start", "runs", ["dut_serial", "start_time_ns"])
    op.create_index("ix_runs_protocol_start", "runs", ["protocol", "start_time_ns"])
    op.create_index("ix_runs_status", "runs", ["status"])
    op.create_index("ix_runs_bench", "runs", ["bench_id"])
    op.create_index("ix_runs_recording", "runs", ["recording"])
    op.create_table(
        "checks",
        sa.Column("id", sa.Integer, primary_key=True, autoincrement=True),
        sa.Column("run_id", sa.String(36), sa.ForeignKey("runs.id", ondelete="CASCADE"),
                  nullable=False),
        sa.Column("name", sa.String(128), nullable=False),
        sa.Column("passed", sa.Boolean, nullable=False),
        sa.Column("value", sa.Float),
        sa.Column("low", sa.Float),
        sa.Column("high", sa.Float),
        sa.Column("unit", sa.String(32), nullable=False),
    )
    op.create_index("ix_checks_run", "checks", ["run_id"])
    op.create_table(
        "metrics",
        sa.Column("run_id", sa.String(36), sa.ForeignKey("runs.id", ondelete="CASCADE"),
                  primary_key=True),
        sa.Column("name", sa.String(128), primary_key=True),
        sa.Column("value", sa.Float),
    )
    op.create_index("ix_metrics_name_value", "metrics", ["name", "value"])


def downgrade() -> None:
    op.drop_table("metrics")
    op.drop_table("checks")
    op.drop_table("runs")
