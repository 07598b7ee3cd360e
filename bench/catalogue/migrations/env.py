"""Alembic's environment: runs the migrations on the connection the catalogue hands over
(``config.attributes["connection"]``), inside the catalogue's own transaction."""

from __future__ import annotations

from alembic import context

from bench.catalogue.schema import metadata

connection = context.config.attributes["connection"]
context.configure(connection=connection, target_metadata=metadata,
                  render_as_batch=connection.dialect.name == "sqlite")
with context.begin_transaction():
    context.run_migrations()
