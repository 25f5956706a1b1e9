"""The database: the embedded server, connections, migrations and the keqa extension."""

from keqa.db.connection import connect, database_url, fresh_database

__all__ = ["connect", "database_url", "fresh_database"]
