"""``keqa data``: where the source data is, and fetching it from its upstreams."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.console import Console
from rich.table import Table

from keqa.data import fetch as fetching
from keqa.data import sources
from keqa.errors import DataMissing
from keqa.paths import writable_dir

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


@app.command()
def fetch(
    only: list[str] = typer.Option([], "--only", metavar="PREFIX",
                                   help="Only the files whose path starts with PREFIX, e.g. conceptnet/cn100k "
                                        "(repeatable)."),
    dest: Path = typer.Option(None, "--dest", metavar="DIR",
                              help="Folder to fill; default: the user cache, where keqa looks for fetched data."),
    mirror: str = typer.Option(None, "--mirror", metavar="URL",
                               help="A data mirror laid out like the data folder (http://, https:// or file://): "
                                    "the only source of the files made by hand in the keqa workplace."),
    upstream_mirror: str = typer.Option(None, "--upstream-mirror", metavar="URL",
                                        help="Stand-in for the upstream hosts: https://HOST/PATH is fetched "
                                             "from URL/HOST/PATH."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress bars."),
) -> None:
    """Download the source data from its upstreams, convert it and verify every file.

    Upstreams (pinned commits, the procthor wheel) and conversions are those each data folder's SOURCE.md names.

    Every file is checked against a pinned checksum; files already there and verified are skipped.

    Exits 4 if a file made by hand in the keqa workplace is missing and no --mirror was given.
    """
    if dest is not None:
        writable_dir(dest, "--dest")
    report = fetching.fetch(dest, only=only, mirror=mirror, upstream_mirror=upstream_mirror, progress=not quiet)
    # One line per file rather than a table: the upstream URLs are too long for a column.
    styles = {"fetched": "green", "skipped": "dim", "needs a mirror": "red"}
    for result in report.results:
        style = styles[result.action]
        console.print(f"[{style}]{result.action:<14}[/{style}] {result.path}  [dim]({result.detail})[/dim]",
                      highlight=False)
    console.print(f"{len(report.having('fetched'))} fetched and verified, {len(report.having('skipped'))} already "
                  f"there and verified, in {report.dest}")
    needs_mirror = report.having("needs a mirror")
    if needs_mirror:
        raise DataMissing(
            f"{len(needs_mirror)} file(s) can only come from a data mirror: "
            f"{', '.join(r.path for r in needs_mirror)}",
            hint="they were made by hand in the keqa workplace (see each folder's SOURCE.md), so no upstream "
                 "has them; run again with --mirror URL, a copy of the data folder")
