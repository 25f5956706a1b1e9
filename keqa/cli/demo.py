"""``keqa demo``: the database, the knowledge graph, and real look-ups with the SQL that made them."""

from __future__ import annotations

from rich.console import Console
from rich.syntax import Syntax

from keqa.db import connect, connection, migrate
from keqa.kg import age, importer

console = Console()

LOOKUPS = [
    ("A phrase to its ConceptNet entity",
     "SELECT keqa.word_to_knowledge_graph_entity('a game')"),
    ("Plurals and articles are stripped by PostgreSQL's own text search",
     "SELECT keqa.word_to_knowledge_graph_entity('the apples'), keqa.word_to_knowledge_graph_entity('knives')"),
    ("A phrase to its AI2-THOR object category",
     "SELECT p, keqa.word_to_scene_object_category(p)\n"
     "  FROM unnest(ARRAY['pillows', 'a salt shaker', 'paper towel roll', 'tv']) AS p"),
    ("Objects used to cut food",
     "SELECT * FROM keqa.knowledge_paths('UsedFor', keqa.word_to_knowledge_graph_entity('cut food'))"),
    ("A type of game equipment, through two IsA hops",
     "SELECT * FROM keqa.knowledge_paths('IsA', keqa.word_to_knowledge_graph_entity('game equipment'), 2)"),
    ("Objects one finds in a refrigerator",
     "SELECT keqa.categories_with_knowledge('AtLocation', keqa.word_to_knowledge_graph_entity('refrigerator'))"),
    ("Is a knife near a salt shaker? The spatial predicates over 3D boxes (cube)",
     "SELECT keqa.box_near(cube(array[0, 0.9, 0], array[0.2, 0.95, 0.03]),\n"
     "                     cube(array[0.3, 0.9, 0], array[0.35, 1.0, 0.05])) AS near"),
]

ROOM = "FloorPlan28_v3"   # a kitchen of the test split
QUESTIONS = [
    "How many apples are there in the room?",
    "What objects that are a type of produce are there in the room?",
    "What objects used to cut food are there in the room?",
    "Are there more mugs than cups in the room?",
    "Is there an object used for keeping food cold near the sink?",
    "Which things on the countertop are in the room?",
]

CYPHER = ("MATCH (c:Category)-[:DENOTES]->(:Entity)-[:IsA*1..2]->(:Entity {uri: '/c/en/game_equipment'}) "
          "RETURN DISTINCT c.name")


def _show(conn, title: str, query: str) -> None:
    console.print(f"\n[bold]{title}[/bold]")
    console.print(Syntax(query + ";", "sql", theme="ansi_dark", background_color="default", word_wrap=True))
    cur = conn.execute(query)
    names = [d.name for d in cur.description]
    rows = [["NULL" if v is None else str(v) for v in row] for row in cur.fetchall()]
    widths = [max(len(x) for x in column) for column in zip(names, *rows[:12])]
    for i, line in enumerate([names, *rows[:12]]):
        text = "  " + "  ".join(cell.ljust(w) for cell, w in zip(line, widths)).rstrip()
        console.print(text, style="dim" if i == 0 else None, soft_wrap=True, highlight=False, markup=False)
    if len(rows) > 12:
        console.print(f"  ... and {len(rows) - 12} more rows", style="dim")


def demo() -> None:
    """Start the database, load the knowledge graph if needed, and show real look-ups with their SQL."""
    where = "the embedded PostgreSQL" if connection.using_embedded() else "KEQA_DATABASE_URL"
    console.print(f"[bold]keqa[/bold]: using {where}")
    applied = migrate.migrate()
    if applied:
        console.print(f"migrated the schema: {', '.join(applied)}")
    with connect() as conn:
        version = conn.execute("SHOW server_version").fetchone()[0]
        ext = conn.execute("SELECT extversion FROM pg_extension WHERE extname = 'keqa'").fetchone()[0]
        console.print(f"PostgreSQL {version}, keqa extension {ext}")
        if conn.execute("SELECT count(*) FROM keqa.kg_edges").fetchone()[0] == 0:
            console.print("loading the ConceptNet knowledge graph (once; about a minute) ...")
            report = importer.import_graph(conn)
            console.print(f"loaded {report.edges:,} edges, {report.restricted_edges:,} in the K-EQA graph")
            if age.available(conn):
                age.mirror(conn)
        counts = conn.execute("SELECT count(*), count(*) FILTER (WHERE restricted) FROM keqa.kg_edges").fetchone()
        console.print(f"knowledge graph: {counts[0]:,} edges, {counts[1]:,} in the K-EQA graph")
        for title, query in LOOKUPS:
            _show(conn, title, query)
        if age.installed(conn):
            console.print("\n[bold]The same graph in Cypher (Apache AGE)[/bold]")
            console.print(Syntax(f"SELECT * FROM cypher('{age.GRAPH}', $$ {CYPHER} $$) AS (category agtype);",
                                 "sql", theme="ansi_dark", background_color="default", word_wrap=True))
            for (name,) in age.cypher(conn, CYPHER, ["category"]):
                console.print(f"  {name}")
        _ask(conn)
    console.print("\nnext: `keqa ask \"...\" --scene ROOM`; `keqa db psql` to query it yourself; `keqa --help`")


def _ask(conn) -> None:
    """Questions in a real room: the model writes the programs, PostgreSQL answers them."""
    from keqa.cli.ask import answer_text
    from keqa.scenes import loader
    from keqa.synth import executor
    from keqa.synth.synthesizer import Synthesizer

    if not conn.execute("SELECT 1 FROM keqa.scene_rooms WHERE room_id = %s", (ROOM,)).fetchone():
        console.print("\nbuilding the rooms of FloorPlan28 from the AI2-THOR data (once) ...")
        loader.load(conn, floorplans=[28], variants=4, progress=False)
        conn.commit()
    synth = Synthesizer.load("pointer")
    console.print(f"\n[bold]Questions in {ROOM}[/bold] (the model writes the SQL; the room's ground-truth "
                  "scene graph answers)")
    for question in QUESTIONS:
        programs = synth.one(question)
        answer = executor.run_answer(conn, programs.answer_sql, ROOM)
        console.print(f"\n  {question}  [bold]{answer_text(conn, answer)}[/bold]", highlight=False)
        console.print(Syntax(programs.answer_sql + ";", "sql", theme="ansi_dark", background_color="default",
                             word_wrap=True))
