"""``keqa ask``: answer a question in a room."""

from __future__ import annotations

import json

import typer
from rich.console import Console

from keqa.db import connect
from keqa.errors import BadInput

console = Console()


def ask(
    question: str = typer.Argument(..., help='The question, e.g. "How many objects used to cut food are there?"'),
    scene: str = typer.Option(..., "--scene", help="The room, e.g. FloorPlan28_v3."),
    graph: str = typer.Option("gt", "--graph", help="gt: the room's ground-truth scene graph (the exploring "
                              "agent's memory comes with a later release)."),
    show_sql: bool = typer.Option(False, "--show-sql", help="Print the answer and plan programs too."),
    beam: int = typer.Option(None, "--beam", min=1, max=16, help="Beam width of the grammar-guided search "
                             "(1: greedy; default: keqa's)."),
    as_json: bool = typer.Option(False, "--json", help="Print JSON: question, scene, answer, answer_sql, plan_sql, graph."),
) -> None:
    """Answer a question in a room: the model writes the programs, PostgreSQL runs them."""
    from keqa.synth import executor
    from keqa.synth.synthesizer import BEAM, Synthesizer, check_words

    if graph != "gt":
        raise BadInput(f"unknown graph {graph!r}", hint="only the ground-truth graph, gt, for now")
    programs = Synthesizer.load("pointer", beam=beam or BEAM).one(question)
    with connect() as conn:
        check_words(conn, programs.answer_sql)
        answer = executor.run_answer(conn, programs.answer_sql, scene, graph)
        text = answer_text(conn, answer)
    if as_json:
        print(json.dumps({"question": question, "scene": scene, "answer": answer, "answer_sql": programs.answer_sql,
                          "plan_sql": programs.plan_sql, "graph": graph}))
        return
    console.print(text, highlight=False)
    if show_sql:
        console.print(f"[dim]answer SQL:[/dim] {programs.answer_sql}", highlight=False, soft_wrap=True)
        console.print(f"[dim]plan SQL:[/dim] {programs.plan_sql}", highlight=False, soft_wrap=True)


def answer_text(conn, answer) -> str:
    """The answer as the dataset writes it: yes/no, a number, or "a loaf of bread and 2 apples"."""
    if isinstance(answer, bool):
        return "yes" if answer else "no"
    if isinstance(answer, int):
        return str(answer)
    from keqa.dataset.grammar import load_grammar
    from keqa.dataset.render import Renderer

    labels = dict(conn.execute("SELECT category, label FROM keqa.object_categories"))
    return Renderer(load_grammar(), labels).list_text([(a["category"], a["count"]) for a in answer])
