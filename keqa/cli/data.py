"""``keqa data``: where the source data is."""

from __future__ import annotations

import typer
from rich.console import Console
from rich.table import Table

from keqa.data import sources
from keqa.errors import DataMissing

app = typer.Typer(help="The source data: AI2-THOR scenes and ConceptNet subsets.", no_args_is_help=True)
console = Console()


@app.command()
def status() -> None:
    """List every source data file and where keqa finds it. Exits 4 if any is missing."""
    table = Table("file", "found at")
    missing = 0
    for relative in sorted(sources.FILES):
        try:
            table.add_row(relative, str(sources.data_file(relative)))
        except DataMissing:
            table.add_row(relative, "[red]missing[/red]")
            missing += 1
    console.print(table)
    if missing:
        console.print(f"{missing} file(s) missing: run `keqa data fetch`, or set KEQA_DATA_DIR")
        raise typer.Exit(4)
