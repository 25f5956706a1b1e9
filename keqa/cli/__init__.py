"""The ``keqa`` command line: one group per part of the architecture.

Every failure a user can cause or meet (bad input, missing data, a database that is down) is a
KeqaError: printed as one clear line with a hint, and a non-zero exit, never a traceback.
"""

from __future__ import annotations

import signal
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
    from keqa.cli import ask, data, dataset, db, demo, eval, kg, memory, scenes, train

    app.add_typer(db.app, name="db")
    app.add_typer(kg.app, name="kg")
    app.add_typer(scenes.app, name="scenes")
    app.add_typer(data.app, name="data")
    app.add_typer(dataset.app, name="dataset")
    app.add_typer(train.app, name="train")
    app.add_typer(eval.app, name="eval")
    app.add_typer(memory.app, name="memory")
    app.command("scan")(memory.scan)
    from keqa.cli import env
    app.add_typer(env.app, name="env")
    app.command("ask")(ask.ask)
    app.command("demo")(demo.demo)


_register()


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
    try:
        code = app(standalone_mode=False)
        raise SystemExit(code if isinstance(code, int) and not isinstance(code, bool) else 0)
    except click_errors.UsageError as err:
        _usage_error(err)
    except click_errors.ClickException as err:
        fail(" ".join(err.format_message().split()), err.exit_code)
    except typer.Abort:
        raise SystemExit(130)
    except KeqaError as err:
        fail(str(err), err.exit_code)
    except psycopg.OperationalError as err:   # the server went away, or refuses this connection
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        fail(f"database unavailable: {first}\n  hint: keqa db status says whether the server runs", 3)
    except psycopg.Error as err:
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        fail(f"database error: {first}")
    except KeyboardInterrupt:
        raise SystemExit(130)
    except BrokenPipeError:
        sys.stderr.close()
        raise SystemExit(0)
    except OSError as err:   # a path a command was given that it cannot read or write
        if err.filename is None:
            raise
        fail(f"cannot use {err.filename}: {err.strerror or err}\n  hint: check the path and its permissions", 2)
