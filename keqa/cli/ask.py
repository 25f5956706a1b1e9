"""``keqa ask``: answer a question in a room."""

from __future__ import annotations

import json

import typer
from rich.console import Console

from keqa.errors import BadInput

console = Console()


def ask(
    question: str = typer.Argument(..., help='The question, e.g. "How many objects used to cut food are there?"'),
    scene: str = typer.Option(..., "--scene", help="The room, e.g. FloorPlan28_v3."),
    graph: str = typer.Option("gt", "--graph", help="gt: the room's ground-truth scene graph; memory: what run "
                              "--run perceived (with --explore: the run the exploring agent makes or extends)."),
    show_sql: bool = typer.Option(False, "--show-sql", help="Print the answer and plan programs too."),
    beam: int = typer.Option(None, "--beam", min=1, max=16, help="Beam width of the grammar-guided search "
                             "(1: greedy; default: keqa's)."),
    as_json: bool = typer.Option(False, "--json", help="Print JSON: question, scene, answer, answer_sql, plan_sql, graph "
                                 "(with --explore also run, stop_reason, frames, moves, path_m, wall_s)."),
    explore: bool = typer.Option(False, "--explore", help="Explore the room first (a new memory run), then answer "
                                 "on what the agent perceived."),
    policy: str = typer.Option("mcts", "--policy", help="With --explore: mcts, greedy, frontier or full (the full scan)."),
    perception: str = typer.Option("gt", "--perception", help="With --explore: gt, noisy or learned."),
    run: int = typer.Option(None, "--run", help="With --graph memory: the memory run to answer on. With --explore: "
                            "a finished run to explore further for this question (questions in turn)."),
    max_steps: int = typer.Option(None, "--max-steps", min=1, help="With --explore: at most this many frames."),
    seed: int = typer.Option(0, "--seed", help="With --explore: the planner's seed (the same seed, the same episode)."),
    agents: int = typer.Option(1, "--agents", help="With --explore: 1 to 5 agents explore one memory together "
                               "(the path is the longest agent's)."),
) -> None:
    """Answer a question in a room: the model writes the programs, PostgreSQL runs them.

    A running `keqa serve` answers it, without loading the model again."""
    if not 1 <= agents <= 5:
        raise BadInput(f"--agents is 1 to 5, not {agents}")
    if agents > 1 and not explore:
        raise BadInput("--agents needs --explore")
    if explore or graph == "memory":
        return _ask_on_memory(question, scene, graph, show_sql, beam, as_json, explore, policy, perception, run,
                              max_steps, seed, agents)
    from keqa import serve

    if graph != "gt":
        raise BadInput(f"unknown graph {graph!r}", hint="the graph is gt or memory")
    found = serve.request({"question": question, "scene": scene, "beam": beam})
    if found is None:   # no server answers: load the model here
        from keqa.db import connect
        from keqa.synth.synthesizer import BEAM, Synthesizer

        found = ground_truth_answer(Synthesizer.load("pointer", beam=beam or BEAM), question, scene, connect)
    if as_json:
        print(json.dumps({"question": question, "scene": scene, "answer": found["answer"],
                          "answer_sql": found["answer_sql"], "plan_sql": found["plan_sql"], "graph": graph}))
        return
    console.print(found["text"], highlight=False)
    if show_sql:
        console.print(f"[dim]answer SQL:[/dim] {found['answer_sql']}", highlight=False, soft_wrap=True)
        console.print(f"[dim]plan SQL:[/dim] {found['plan_sql']}", highlight=False, soft_wrap=True)


def ground_truth_answer(synth, question: str, scene: str, connection) -> dict:
    """The programs ``synth`` writes for the question and their answer on the room's ground-truth graph:
    answer, text, answer_sql, plan_sql. ``connection()`` gives the database's connection as a context;
    a question the model cannot read fails before it is asked for. `keqa serve` answers with this too."""
    from keqa.synth import executor
    from keqa.synth.synthesizer import read

    programs = read(synth, question, connection)
    with connection() as conn:
        answer = executor.run_answer(conn, programs.answer_sql, scene, "gt")
        return {"answer": answer, "text": answer_text(conn, answer), "answer_sql": programs.answer_sql,
                "plan_sql": programs.plan_sql}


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


def _ask_on_memory(question, scene, graph, show_sql, beam, as_json, explore, policy, perception, run, max_steps,
                   seed, agents=1) -> None:
    """--explore (a new run, then the answer on it) or --graph memory --run RUN (the answer on that run)."""
    from keqa import answer as answering
    from keqa.db import connect, migrate
    from keqa.perception import MODES

    if not explore and run is None:
        raise BadInput("--graph memory needs --run RUN (or --explore to make one)")
    if graph not in ("gt", "memory"):
        raise BadInput(f"unknown graph {graph!r}", hint="the graph is gt or memory")
    if policy not in answering.POLICY_NAMES:
        raise BadInput(f"unknown policy {policy!r}", hint="policies: " + ", ".join(answering.POLICY_NAMES))
    if perception not in MODES:
        raise BadInput(f"unknown perception {perception!r}", hint="perception modes: " + ", ".join(MODES))
    if agents > 1 and (policy == "full" or run is not None):
        raise BadInput("several agents explore a new run with a planner (not the full scan, nor --run)")
    migrate.migrate()
    with connect() as conn:
        programs = answering.programs_for(conn, question, beam)
        if explore:
            out = answering.explore_and_answer(conn, scene, question, programs, policy=policy, perception=perception,
                                               max_steps=max_steps, seed=seed, extend=run, agents=agents)
            if out["error"]:
                raise BadInput(out["error"])
            result = out["answer"]
        else:
            result = answering.answer_on(conn, programs.answer_sql, scene, "memory", run)
            out = {"run": run}
        text = answer_text(conn, result)
    if as_json:
        fields = {k: out[k] for k in ("run", "stop_reason", "frames", "moves", "path_m", "wall_s", "episode", "agents",
                                      "agent_paths_m") if k in out}
        print(json.dumps({"question": question, "scene": scene, "answer": result, "answer_sql": programs.answer_sql,
                          "plan_sql": programs.plan_sql, "graph": "memory", **fields}))
        return
    console.print(text, highlight=False)
    if explore:
        console.print(f"[dim]explored with {policy}: path {out['path_m']:.2f} m ({out['moves']} grid moves), "
                      f"{out['frames']} frames, stopped: {out['stop_reason']}; run {out['run']}, "
                      f"{out['wall_s']:.1f} s[/dim]", highlight=False)
        if out.get("agents", 1) > 1:
            console.print(f"[dim]{out['agents']} agents; paths " + ", ".join(f"{p:.2f}" for p in out["agent_paths_m"])
                          + " m (the longest is the path)[/dim]", highlight=False)
    if show_sql:
        console.print(f"[dim]answer SQL:[/dim] {programs.answer_sql}", highlight=False, soft_wrap=True)
        console.print(f"[dim]plan SQL:[/dim] {programs.plan_sql}", highlight=False, soft_wrap=True)
