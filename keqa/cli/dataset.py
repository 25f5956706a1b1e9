"""``keqa dataset``: generate the K-EQA questions, and describe them."""

from __future__ import annotations

import json
from pathlib import Path

import typer
from rich.console import Console
from rich.table import Table

from keqa.db import connect, migrate
from keqa.errors import BadInput
from keqa.paths import writable_file

app = typer.Typer(help="The K-EQA dataset: questions, their programs and answers.", no_args_is_help=True)
console = Console()


@app.command()
def generate(
    subset: str = typer.Option(..., "--subset", help="keqa (one filter per group) or extension (2-3 filters)."),
    rooms: list[str] = typer.Option(None, "--rooms", help="Only these rooms (repeatable; default: every room)."),
    workers: int = typer.Option(1, "--workers", min=1, help="Worker processes."),
    seed: int = typer.Option(0, "--seed", help="The same seed gives the same dataset, byte for byte."),
    out: Path = typer.Option(None, "--out", help="The JSONL file (default: datasets/SUBSET.jsonl in keqa's home)."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress bars."),
) -> None:
    """Generate a subset's questions for the rooms in the database (replacing theirs), and write JSONL."""
    from keqa.dataset.generate import default_output, generate as run

    if subset not in ("keqa", "extension"):
        raise BadInput(f"unknown subset {subset!r}", hint="keqa or extension")
    writable_file(out or default_output(subset), "--out", make_folder=out is None)   # before any work: a failed write must not follow a commit
    migrate.migrate()
    report = run(subset, rooms or None, workers=workers, seed=seed, out=out, progress=not quiet)
    console.print(f"{report.questions:,} questions for {report.rooms:,} rooms ({report.candidates:,} candidates "
                  f"evaluated; every answer program checked on PostgreSQL)")
    console.print("balanced per " + ", ".join(f"{u} in {split}" for split, u in report.balanced_by.items())
                  + " (each chosen question, or sub-tag, asked equally often with every answer)")
    console.print(f"wrote {report.out}; took {report.seconds['total']:.0f} s")


@app.command()
def stats(as_json: bool = typer.Option(False, "--json", help="Print JSON.")) -> None:
    """The dataset's sizes and answer distributions per subset, split and question type."""
    from keqa.dataset.stats import dataset_stats

    migrate.migrate()
    with connect() as conn:
        s = dataset_stats(conn)
    if as_json:
        typer.echo(json.dumps(s, indent=2))
        return
    if not s:
        console.print("no questions yet: run `keqa dataset generate --subset keqa`")
        return
    for subset, splits in s.items():
        for split, d in splits.items():
            table = Table("type", "questions", "share", "answers",
                          title=f"{subset} {split}: {d['questions']:,} questions, {d['rooms']:,} rooms "
                                f"({d['per_room']['min']}-{d['per_room']['max']} per room)")
            for qtype, e in d["types"].items():
                answers = ", ".join(f"{a}: {n:,} ({n / e['count']:.0%})" for a, n in e["answers"].items())
                table.add_row(qtype, f"{e['count']:,}", f"{e['share']:.0%}", answers)
            console.print(table)


@app.command()
def show(room: str = typer.Argument(..., help="A room id, e.g. FloorPlan28_v3."),
         subset: str = typer.Option(None, "--subset", help="Only this subset."),
         programs: bool = typer.Option(False, "--programs", help="Show the answer and plan programs too.")) -> None:
    """The questions of a room, with their answers."""
    with connect() as conn:
        rows = conn.execute("""
            SELECT question_id, question, answer_text, answer_sql, plan_sql FROM keqa.dataset_questions
             WHERE room_id = %s AND (%s::text IS NULL OR subset = %s) ORDER BY question_id""",
                            (room, subset, subset)).fetchall()
    if not rows:
        raise BadInput(f"no questions for room {room!r}", hint="check the room id, or generate the dataset first")
    for qid, question, answer, answer_sql, plan_sql in rows:
        console.print(f"[bold]{qid}[/bold] {question}  ->  {answer}", highlight=False)
        if programs:
            console.print(f"  answer: {answer_sql}", style="dim", highlight=False)
            console.print(f"  plan:   {plan_sql}", style="dim", highlight=False)
