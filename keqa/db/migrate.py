"""Schema migrations: the ordered steps of migrations/, applied and rolled back with yoyo.

Each step is a plain SQL file with its rollback beside it. Applying or rolling back twice is safe:
a step already applied (or already rolled back) is left alone.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import psycopg

from keqa.db.connection import database_url, open_connection
from keqa.errors import BadInput, KeqaError
from keqa.paths import resource_dir


@dataclass
class StepState:
    step: str
    applied: bool


def _yoyo_url(url: str) -> str:
    """A yoyo URL (scheme postgresql+psycopg) carrying every connection parameter of ``url``."""
    from yoyo.connections import DatabaseURI

    params = psycopg.conninfo.conninfo_to_dict(url)
    database = params.pop("dbname", None)
    return str(DatabaseURI("postgresql+psycopg", None, None, None, None, f"/{database or ''}", params))


def _backend_and_migrations(url: str | None):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        import yoyo

    url = url or database_url()
    open_connection(url).close()  # a clear error if the server is down, before yoyo tries
    backend = yoyo.get_backend(_yoyo_url(url))
    migrations = yoyo.read_migrations(str(resource_dir("migrations")))
    return backend, migrations


def steps() -> list[str]:
    """Every step's id, in order."""
    return sorted(p.stem for p in resource_dir("migrations").glob("*.sql") if not p.stem.endswith(".rollback"))


def _check_step(step: str) -> None:
    if step not in steps():
        raise BadInput(f"no migration step {step!r}", hint="steps: " + ", ".join(steps()))


def status(url: str | None = None) -> list[StepState]:
    backend, migrations = _backend_and_migrations(url)
    applied = {m.id for m in migrations if backend.is_applied(m)}
    return [StepState(s, s in applied) for s in steps()]


def _run(action: str, do) -> list[str]:
    try:
        return do()
    except psycopg.Error as err:
        message = str(err).strip().splitlines()[0]
        hint = None
        if "extension \"keqa\"" in message and ("not available" in message or "control file" in message):
            hint = ("install the keqa extension into this server first: "
                    "make -C extensions/keqa install PG_CONFIG=/path/to/pg_config")
        raise KeqaError(f"{action} failed: {message}", hint=hint) from None


def migrate(url: str | None = None, target: str | None = None) -> list[str]:
    """Apply every step not yet applied (up to and including ``target``); return the ids applied."""
    if target:
        _check_step(target)
    backend, migrations = _backend_and_migrations(url)

    def do():
        with backend.lock():
            todo = backend.to_apply(migrations)
            if target:
                todo = todo.filter(lambda m: m.id <= target)
            backend.apply_migrations(todo)
            return [m.id for m in todo]

    return _run("migration", do)


def rollback(url: str | None = None, to: str | None = None, everything: bool = False) -> list[str]:
    """Roll back the last applied step, or every step after ``to``, or all; return the ids rolled back."""
    if to:
        _check_step(to)
    backend, migrations = _backend_and_migrations(url)

    def do():
        with backend.lock():
            applied = backend.to_rollback(migrations)  # newest first
            if everything:
                todo = applied
            elif to:
                todo = applied.filter(lambda m: m.id > to)
            else:
                todo = applied[:1]
            backend.rollback_migrations(todo)
            return [m.id for m in todo]

    return _run("rollback", do)
