"""Alembic migrations of the run catalogue (shipped in the package: the wheel migrates too)."""
