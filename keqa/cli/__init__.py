"""The ``keqa`` command line: one group per part of the architecture.

Every failure a user can cause or meet (bad input, missing data, a database that is down) is a
KeqaError: printed as one clear line with a hint, and a non-zero exit, never a traceback.
"""

from __future__ import annotations

import signal
import sys

import typer

from keqa.errors import KeqaError

_app = typer.Typer(
    name="keqa",
    help="Knowledge-based embodied question answering that lives in PostgreSQL.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    context_settings={"help_option_names": ["-h", "--help"]},
)


@_app.callback()
def _keqa() -> None:
    """Knowledge-based embodied question answering that lives in PostgreSQL."""


# Every command: (its module in keqa.cli, the object there, a group of commands or one command), in
# the order --help lists them. A command line imports only the module of the command it names (a cold
# `keqa ask` need not import numpy, open3d's perception or the data fetcher); `--help`, an unknown
# command and `from keqa.cli import app` get them all.
COMMANDS = {
    "db": ("db", "app", True), "kg": ("kg", "app", True), "scenes": ("scenes", "app", True),
    "data": ("data", "app", True), "dataset": ("dataset", "app", True), "train": ("train", "app", True),
    "eval": ("eval", "app", True), "memory": ("memory", "app", True), "scan": ("memory", "scan", False),
    "env": ("env", "app", True), "ask": ("ask", "ask", False), "serve": ("serve", "serve", False),
    "demo": ("demo", "demo", False),
}
_registered: set[str] = set()


def _register(only: str | None = None) -> typer.Typer:
    import importlib

    for name, (module, attribute, group) in COMMANDS.items():
        if name in _registered or (only is not None and name != only):
            continue
        target = getattr(importlib.import_module(f"keqa.cli.{module}"), attribute)
        if group:
            _app.add_typer(target, name=name)
        else:
            _app.command(name)(target)
        _registered.add(name)
    return _app


def __getattr__(name: str):
    if name == "app":   # `from keqa.cli import app`: the app with every command registered
        return _register()
    raise AttributeError(name)


def fail(message: str, code: int = 1) -> None:
    typer.secho(f"error: {message}", fg=typer.colors.RED, err=True)
    raise SystemExit(code)


def _interrupted(signum, frame):
    # Said before the KeyboardInterrupt unwinds: open transactions roll back, typer exits 130.
    typer.secho("interrupted: what was being written is rolled back", err=True)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    raise KeyboardInterrupt


def _usage_error(err) -> None:
    """A value the command line cannot take (click's usage errors): one line and a hint, exit 2."""
    if type(err).__name__ == "NoArgsIsHelpError":   # no arguments: the help, as click shows it
        err.show()
        raise SystemExit(err.exit_code)
    command = err.ctx.command_path if getattr(err, "ctx", None) is not None else "keqa"
    message = " ".join(err.format_message().split())
    fail(f"{message}\n  hint: {command} --help says what it takes", 2)


def main() -> None:
    from typer._click import exceptions as click_errors   # the click typer carries

    signal.signal(signal.SIGINT, _interrupted)
    first = sys.argv[1] if len(sys.argv) > 1 else None
    _register(first if first in COMMANDS else None)
    try:
        code = _app(standalone_mode=False)
        raise SystemExit(code if isinstance(code, int) and not isinstance(code, bool) else 0)
    except click_errors.UsageError as err:
        _usage_error(err)
    except click_errors.ClickException as err:
        fail(" ".join(err.format_message().split()), err.exit_code)
    except typer.Abort:
        raise SystemExit(130)
    except KeqaError as err:
        fail(str(err), err.exit_code)
    except KeyboardInterrupt:
        raise SystemExit(130)
    except BrokenPipeError:
        sys.stderr.close()
        raise SystemExit(0)
    except OSError as err:   # a path a command was given that it cannot read or write
        if err.filename is None:
            raise
        fail(f"cannot use {err.filename}: {err.strerror or err}\n  hint: check the path and its permissions", 2)
    except Exception as err:
        _database_error(err)


def _database_error(err: Exception) -> None:
    """A psycopg error no command turned into a KeqaError: one line; anything else is a bug, raised.
    psycopg is looked up, not imported: a command that talked to no database raised none (and a
    `keqa ask` answered by `keqa serve` never imports it)."""
    psycopg = sys.modules.get("psycopg")
    if psycopg is None or not isinstance(err, psycopg.Error):
        raise err
    first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
    if isinstance(err, psycopg.OperationalError):   # the server went away, or refuses this connection
        fail(f"database unavailable: {first}\n  hint: keqa db status says whether the server runs", 3)
    if isinstance(err, (psycopg.errors.UndefinedFunction, psycopg.errors.UndefinedTable,
                        psycopg.errors.UndefinedColumn)) and (pending := _pending_steps()):
        steps = f"{len(pending)} migration step" + ("s" if len(pending) > 1 else "")
        fail(f"database error: {first}\n  hint: the database is behind this keqa ({steps} not applied, "
             f"from {pending[0]}): run keqa db migrate")
    fail(f"database error: {first}")


def _pending_steps() -> list[str]:
    """The migration steps the database has not applied (none where that cannot be told)."""
    from keqa.db import migrate

    try:
        return [s.step for s in migrate.status() if not s.applied]
    except Exception:   # the question is asked only to give a hint; without one, the error stands
        return []
