"""The catalogue's tables (SQLAlchemy Core): one row per run in ``runs``, its acceptance checks
in ``checks`` and its headline metrics, flattened to ``name -> value``, in ``metrics``.

Ids are UUIDs made by the writer (``run_id`` of the recording), so any number of benches can
write to one server at once with no collision; ``checks.id`` is the server's own sequence. The
schema is created and changed only by the Alembic migrations in ``migrations/versions``.
"""

from __future__ import annotations

from sqlalchemy import (
    BigInteger,
    Boolean,
    Column,
    Float,
    ForeignKey,
    Index,
    Integer,
    MetaData,
    String,
    Table,
    Text,
)

metadata = MetaData()

runs = Table(
    "runs", metadata,
    Column("id", String(36), primary_key=True),
    Column("kind", String(16), nullable=False),  # run | paper | study
    Column("protocol", String(64), nullable=False),
    Column("status", String(16), nullable=False),  # success | fail | abort | interrupted
    Column("reason", Text, nullable=False),
    Column("start_time_ns", BigInteger, nullable=False),
    Column("duration_s", Float),
    Column("wall_s", Float),
    Column("dut_serial", String(128)),
    Column("dut_model", String(128), nullable=False),
    Column("operator", String(128), nullable=False),
    Column("bench_id", String(128), nullable=False),
    Column("backend", String(32), nullable=False),
    Column("host", String(255), nullable=False),
    Column("software_version", String(64), nullable=False),
    Column("config_sha256", String(64), nullable=False),
    Column("config_git_commit", String(64)),
    Column("config_git_dirty", Boolean),
    Column("seed", Integer),
    Column("clock", String(16), nullable=False),
    Column("run_dir", Text, nullable=False),
    Column("recording", Text, nullable=False),
    Column("summary_path", Text),
    Column("calibrations", Text, nullable=False),  # JSON list
    Column("record", Text, nullable=False),  # JSON: the whole summary (or what a scan found)
    Column("indexed_at_ns", BigInteger, nullable=False),
    Index("ix_runs_start", "start_time_ns"),
    Index("ix_runs_dut_start", "dut_serial", "start_time_ns"),
    Index("ix_runs_protocol_start", "protocol", "start_time_ns"),
    Index("ix_runs_status", "status"),
    Index("ix_runs_bench", "bench_id"),
    Index("ix_runs_recording", "recording"),
)

checks = Table(
    "checks", metadata,
    Column("id", Integer, primary_key=True, autoincrement=True),
    Column("run_id", String(36), ForeignKey("runs.id", ondelete="CASCADE"), nullable=False),
    Column("name", String(128), nullable=False),
    Column("passed", Boolean, nullable=False),
    Column("value", Float),
    Column("low", Float),
    Column("high", Float),
    Column("unit", String(32), nullable=False),
    Index("ix_checks_run", "run_id"),
)

metrics = Table(
    "metrics", metadata,
    Column("run_id", String(36), ForeignKey("runs.id", ondelete="CASCADE"), primary_key=True),
    Column("name", String(128), primary_key=True),
    Column("value", Float),
    Index("ix_metrics_name_value", "name", "value"),
)
