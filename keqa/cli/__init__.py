"""The ``keqa`` command line: one group per part of the architecture.

Every failure a user can cause or meet (bad input, missing data, a database that is down) is a
KeqaError: printed as one clear line with a hint, and a non-zero exit, never a traceback.
"""

from __future__ import annotations

import sys

import psycopg
import typer

from keqa.errors import KeqaError

app = typer.Typer(
    name="keqa",
    help="Knowledge-based embodied question answering that lives in PostgreSQL.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    context_settings={"help_option_names": ["-h", "--help"]},
)


def _register() -> None:
    from keqa.cli import data, db, demo, kg

    app.add_typer(db.app, name="db")
    app.add_typer(kg.app, name="kg")
    app.add_typer(data.app, name="data")
    app.command("demo")(demo.demo)


_register()


def fail(message: str, code: int = 1) -> None:
    typer.secho(f"error: {message}", fg=typer.colors.RED, err=True)
    raise SystemExit(code)


def main() -> None:
    try:
        app()
    except KeqaError as err:
        fail(str(err), err.exit_code)
    except psycopg.Error as err:
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        fail(f"database error: {first}")
    except KeyboardInterrupt:
        typer.secho("interrupted; nothing half-written was kept", err=True)
        raise SystemExit(130)
    except BrokenPipeError:
        sys.stderr.close()
        raise SystemExit(0)
