"""``keqa kg``: import, export and inspect the ConceptNet knowledge graph."""

from __future__ import annotations

import json
from enum import Enum
from pathlib import Path

import typer
from rich.console import Console
from rich.table import Table

from keqa.db import connect, migrate
from keqa.errors import BadInput, DataMissing
from keqa.paths import writable_file
from keqa.kg import age, conceptnet, importer, rdf
from keqa.kg.stats import graph_stats

app = typer.Typer(help="The ConceptNet knowledge graph inside PostgreSQL.", no_args_is_help=True)
console = Console()


class Graph(str, Enum):
    restricted = "restricted"
    all = "all"


def ensure_schema() -> None:
    """Commands that need the schema bring it up to date first (migrating is idempotent)."""
    migrate.migrate()


def print_report(report: importer.ImportReport, mirror: age.MirrorReport | None, age_missing: bool) -> None:
    read = ", ".join(f"{s} {n:,}" for s, n in report.read.items())
    console.print(f"read {sum(report.read.values()):,} edges ({read})")
    console.print(f"left out {sum(report.rejected.values()):,} edges that use an object word in another sense, "
                  f"{report.self_loops:,} self-loops")
    console.print(f"knowledge graph: {report.entities:,} entities, {report.edges:,} edges; "
                  f"K-EQA graph (touching a type, directly or by IsA): {report.restricted_edges:,} edges "
                  "(the paper kept 7,451)")
    console.print(f"object categories: {report.categories}, {report.linked_categories} linked to ConceptNet; "
                  f"IsA closure: {report.closure_rows:,} (category, ancestor) pairs")
    if mirror:
        console.print(f"Apache AGE graph '{age.GRAPH}': {mirror.vertices:,} vertices, {mirror.edges:,} edges")
    elif age_missing:
        console.print("[yellow]Apache AGE is not available on this server: no Cypher graph "
                      "(everything else works).[/yellow]")
    console.print(f"took {report.seconds:.1f} s")


@app.command("import")
def import_(
    source: list[str] = typer.Option(list(conceptnet.SOURCES), "--source", "-s",
                                     help="ConceptNet subsets to load: cn100k, twc, aloof (repeatable)."),
    rdf_file: Path = typer.Option(None, "--rdf", help="Load the graph from an RDF file instead."),
    rdf_format: str = typer.Option(None, "--format", help="RDF format (nt, ttl, jsonld); default from the file name."),
    no_age: bool = typer.Option(False, "--no-age", help="Do not build the Apache AGE (Cypher) mirror."),
    replace: bool = typer.Option(False, "--replace", help="Import even a graph with no edges, or under a tenth "
                                 "of the edges there are now (refused otherwise)."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress bars."),
) -> None:
    """Load the knowledge graph, replacing the one in the database (in one transaction)."""
    unknown = sorted(set(source) - set(conceptnet.SOURCES))
    if unknown:
        raise BadInput(f"unknown ConceptNet subset {', '.join(unknown)}",
                       hint=f"choose from {', '.join(conceptnet.SOURCES)}")
    if rdf_file is not None:
        rdf.rdf_format(rdf_file, rdf_format)
        if not rdf_file.is_file():
            raise DataMissing(f"RDF file {rdf_file} not found", hint="keqa kg export FILE writes one")
    ensure_schema()
    edges = rdf.read_edges(rdf_file, rdf_format) if rdf_file else None
    with connect() as conn:
        report = importer.import_graph(conn, edges, sources=tuple(source), progress=not quiet, replace=replace)
        has_age = age.available(conn)
        mirror = None if no_age or not has_age else age.mirror(conn)
    print_report(report, mirror, age_missing=not has_age)


@app.command()
def export(
    path: Path = typer.Argument(..., help="File to write; the format follows its ending (.nt, .ttl, .jsonld)."),
    rdf_format: str = typer.Option(None, "--format", help="nt, ttl or jsonld, whatever the file is called."),
    graph: Graph = typer.Option(Graph.restricted, help="The K-EQA graph, or every imported edge."),
) -> None:
    """Write the knowledge graph as RDF (N-Triples, Turtle or JSON-LD)."""
    rdf.rdf_format(path, rdf_format)  # a bad format or path fails before any work
    writable_file(path, "the RDF file")
    with connect() as conn:
        n = rdf.export(conn, path, rdf_format, graph.value)
    console.print(f"wrote {n:,} triples to {path}")


@app.command()
def stats(as_json: bool = typer.Option(False, "--json", help="Print JSON.")) -> None:
    """Counts of the imported knowledge graph."""
    ensure_schema()
    with connect() as conn:
        s = graph_stats(conn)
    if as_json:
        typer.echo(json.dumps(s, indent=2))
        return
    table = Table("", "count", title="keqa knowledge graph")
    for key in ("entities", "edges", "keqa_graph_edges", "keqa_graph_direct_edges", "rejected_wrong_sense",
                "edges_in_several_sources", "categories", "categories_linked_exact",
                "categories_linked_fallback_only", "categories_unlinked"):
        table.add_row(key.replace("_", " "), f"{s[key]:,}")
    for name, n in s["edges_by_source"].items():
        table.add_row(f"edges from {name}", f"{n:,}")
    for name, n in s["keqa_graph_by_relation"].items():
        table.add_row(f"K-EQA graph {name}", f"{n:,}")
    for hops, n in s["isa_closure_by_hops"].items():
        table.add_row(f"IsA ancestors at {hops} hops", f"{n:,}")
    console.print(table)
    if s["edges"] == 0:
        console.print("the graph is empty: run `keqa kg import`")


@app.command()
def link(phrase: str = typer.Argument(..., help='A phrase as a question says it: "a game", "pillows".')) -> None:
    """Show the entity and the object category a phrase links to."""
    with connect() as conn:
        entity, category = conn.execute(
            "SELECT keqa.word_to_knowledge_graph_entity(%s), keqa.word_to_scene_object_category(%s)",
            (phrase, phrase)).fetchone()
    console.print(f"knowledge-graph entity: {entity or '(none close)'}")
    console.print(f"object category:        {category or '(none close)'}")


@app.command()
def query(
    relation: str = typer.Argument(..., help="A ConceptNet relation: UsedFor, IsA, AtLocation, ..."),
    phrase: str = typer.Argument(..., help='What it relates to, as a question says it: "cut food".'),
    hops: int = typer.Option(1, "--hops", min=1, max=4, help="Edges in the chain: 1 = the type's own knowledge."),
) -> None:
    """Which object categories have RELATION to PHRASE, and why."""
    with connect() as conn:
        entity = conn.execute("SELECT keqa.word_to_knowledge_graph_entity(%s)", (phrase,)).fetchone()[0]
        if entity is None:
            raise BadInput(f"no knowledge-graph entity is close to {phrase!r}")
        if conn.execute("SELECT keqa.kg_relation(%s)", (relation,)).fetchone()[0] is None:
            raise BadInput(f"unknown relation {relation!r}", hint="e.g. UsedFor, IsA, AtLocation, CapableOf")
        rows = conn.execute("SELECT category, hops, path FROM keqa.knowledge_paths(%s, %s, %s)",
                            (relation, entity, hops)).fetchall()
    console.print(f"{phrase!r} -> {entity}")
    for category, n, path in rows:
        console.print(f"  {category:<16} {n} hop{'s' if n > 1 else ' '}  {path}")
    if not rows:
        console.print("  no object category")


@app.command()
def cypher(
    query_text: str = typer.Argument(..., metavar="QUERY", help="A Cypher query over the AGE mirror."),
    columns: str = typer.Option("result", "--columns", help="Comma-separated names of what it RETURNs."),
) -> None:
    """Run a Cypher query on the Apache AGE mirror of the K-EQA graph."""
    names = [c.strip() for c in columns.split(",") if c.strip()]
    age.check_query(query_text, names)   # before the database
    with connect() as conn:
        if not age.installed(conn):
            raise BadInput("Apache AGE is not installed in this database",
                           hint="it comes with the embedded server; run `keqa kg import` to build the mirror")
        for row in age.cypher(conn, query_text, names):
            typer.echo("\t".join(str(v) for v in row))
