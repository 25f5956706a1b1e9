"""``keqa db``: the server, the schema migrations, psql."""

from __future__ import annotations

import os
import subprocess

import typer
from rich.console import Console
from rich.table import Table

from keqa.db import connection, extension, migrate as migrations, server
from keqa.errors import BadInput

app = typer.Typer(help="The PostgreSQL server keqa uses: embedded by default, or KEQA_DATABASE_URL.",
                  no_args_is_help=True)
console = Console()


@app.command()
def start() -> None:
    """Start the embedded PostgreSQL (once; later commands reuse it)."""
    if not connection.using_embedded():
        console.print("KEQA_DATABASE_URL is set: keqa uses that server and starts none of its own.")
        return
    url = server.start()
    st = server.status()
    console.print(f"embedded PostgreSQL running (pid {st.pid}), data in {st.data_directory}")
    console.print(f"url: {url}")


@app.command()
def stop() -> None:
    """Stop the embedded PostgreSQL."""
    if not connection.using_embedded():
        console.print("KEQA_DATABASE_URL is set: that server is not keqa's to stop.")
        return
    if server.stop():
        console.print("embedded PostgreSQL stopped")
    else:
        console.print("embedded PostgreSQL was not running")


@app.command()
def status() -> None:
    """Say which server keqa uses, whether it runs, and what its database holds.

    Exits 3 when the server is not running (it does not start it).
    """
    if connection.using_embedded():
        st = server.status()
        if not st.running:
            console.print(f"embedded PostgreSQL: stopped (data directory {st.data_directory})")
            raise typer.Exit(3)
        console.print(f"embedded PostgreSQL: running, pid {st.pid}, data directory {st.data_directory}")
        url = st.url
    else:
        url = os.environ["KEQA_DATABASE_URL"]
        console.print(f"KEQA_DATABASE_URL: {connection.describe(url)}")
    with connection.connect(url) as conn:
        version = conn.execute("SHOW server_version").fetchone()[0]
        ext = conn.execute("SELECT extversion FROM pg_extension WHERE extname = 'keqa'").fetchone()
        age = conn.execute("SELECT extversion FROM pg_extension WHERE extname = 'age'").fetchone()
        console.print(f"PostgreSQL {version}; keqa extension {ext[0] if ext else 'not installed'}"
                      f" (available: {', '.join(extension.versions())}); "
                      f"Apache AGE {age[0] if age else 'not installed'}")
    table = Table("migration step", "applied")
    for step in migrations.status(url):
        table.add_row(step.step, "yes" if step.applied else "no")
    console.print(table)


@app.command()
def url() -> None:
    """Print the connection URL of the keqa database (starting the embedded server if needed)."""
    typer.echo(connection.database_url())


@app.command()
def migrate(to: str = typer.Option(None, "--to", help="Apply steps up to and including this one.")) -> None:
    """Apply the schema migrations not yet applied (safe to run again)."""
    applied = migrations.migrate(target=to)
    console.print(f"applied: {', '.join(applied)}" if applied else "the schema is up to date")


@app.command()
def rollback(
    to: str = typer.Option(None, "--to", help="Roll back every step after this one."),
    everything: bool = typer.Option(False, "--all", help="Roll back every step."),
) -> None:
    """Roll back the last applied migration step (or --to STEP, or --all)."""
    if to is not None and everything:
        raise BadInput("--to and --all say different things", hint="give one: --to STEP keeps STEP, --all keeps nothing")
    done = migrations.rollback(to=to, everything=everything)
    console.print(f"rolled back: {', '.join(done)}" if done else "nothing to roll back")


@app.command(context_settings={"allow_extra_args": True, "ignore_unknown_options": True})
def psql(ctx: typer.Context) -> None:
    """Open psql on the keqa database, search_path set to keqa (and AGE's ag_catalog where installed).

    Arguments after the command go to psql: keqa db psql -c "SELECT ..."
    """
    db_url = connection.database_url()
    with connection.connect(db_url) as conn:
        has_age = conn.execute("SELECT 1 FROM pg_extension WHERE extname = 'age'").fetchone() is not None
        superuser = conn.execute("SELECT rolsuper FROM pg_roles WHERE rolname = current_user").fetchone()[0]
    options = ["-c search_path=keqa,public" + (",ag_catalog" if has_age else "")]
    if has_age and superuser:  # Cypher needs AGE's library loaded in the session
        options.append("-c session_preload_libraries=age")
    env = dict(os.environ, PGOPTIONS=" ".join(options))
    psql_bin = server.bin_directory() / "psql"
    raise typer.Exit(subprocess.call([str(psql_bin), db_url, *ctx.args], env=env))
