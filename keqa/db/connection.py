"""Which PostgreSQL keqa talks to, and connecting to it.

``KEQA_DATABASE_URL`` names any PostgreSQL >= 15; without it keqa starts (or reuses) its embedded
PostgreSQL 18. Connection failures become one clear error, never a traceback.
"""

from __future__ import annotations

import os
from contextlib import contextmanager
from typing import Iterator

import psycopg

from keqa.errors import BadInput, DatabaseUnavailable

MIN_SERVER_VERSION = 150000


def using_embedded() -> bool:
    return not os.environ.get("KEQA_DATABASE_URL")


def database_url() -> str:
    url = os.environ.get("KEQA_DATABASE_URL")
    if url:
        return url
    from keqa.db import server

    return server.start()


def describe(url: str) -> str:
    """The URL without a password, for messages."""
    try:
        info = psycopg.conninfo.conninfo_to_dict(url)
    except psycopg.ProgrammingError:
        return "<unparseable KEQA_DATABASE_URL>"
    info.pop("password", None)
    host = info.get("host", "localhost")
    return f"{info.get('user', '')}@{host}:{info.get('port', 5432)}/{info.get('dbname', '')}"


def open_connection(url: str | None = None, *, autocommit: bool = False) -> psycopg.Connection:
    url = url or database_url()
    try:
        conn = psycopg.connect(url, autocommit=autocommit, connect_timeout=10)
    except psycopg.OperationalError as err:
        reason = str(err).strip().splitlines()[-1] if str(err).strip() else type(err).__name__
        where = "KEQA_DATABASE_URL" if not using_embedded() else "the embedded server"
        raise DatabaseUnavailable(
            f"cannot connect to PostgreSQL at {describe(url)} ({where}): {reason}",
            hint="start that server, fix KEQA_DATABASE_URL, or unset it to use keqa's embedded PostgreSQL",
        ) from None
    except psycopg.ProgrammingError as err:
        reason = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise BadInput(f"KEQA_DATABASE_URL is not a valid PostgreSQL URL: {reason}",
                       hint="e.g. postgresql://user@host/db, or unset it to use keqa's embedded PostgreSQL") from None
    if conn.info.server_version < MIN_SERVER_VERSION:
        version = conn.info.server_version
        conn.close()
        raise DatabaseUnavailable(
            f"PostgreSQL {version // 10000}.{version % 10000} at {describe(url)} is too old; keqa needs 15 or newer"
        )
    return conn


@contextmanager
def connect(url: str | None = None, *, autocommit: bool = False) -> Iterator[psycopg.Connection]:
    """A connection that commits on success and rolls back on error."""
    conn = open_connection(url, autocommit=autocommit)
    try:
        with conn:
            yield conn
    finally:
        conn.close()


def fresh_database(url: str, name: str) -> str:
    """Create (or recreate) an empty database named ``name`` on the server of ``url``; its URL.
    Benchmarks and tests work in such databases and leave the user's alone."""
    params = psycopg.conninfo.conninfo_to_dict(url)
    with psycopg.connect(url, autocommit=True) as c:
        c.execute(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)')
        c.execute(f'CREATE DATABASE "{name}"')
    params["dbname"] = name
    return psycopg.conninfo.make_conninfo(**params)
