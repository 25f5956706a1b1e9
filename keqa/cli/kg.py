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
    c = report.curated
    console.print(f"curated K-EQA graph: {c['clauses_reviewed']:,} clauses reviewed, {c['clauses_kept']:,} kept; "
                  f"{c['triplets']:,} (type, relation, entity) triplets, {c['triplets_added_by_review']:,} of them "
                  "added by the review")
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
    c = s["curated"]
    for key in ("clauses_reviewed", "clauses_kept", "clauses_dropped", "triplets", "triplets_from_conceptnet",
                "triplets_added_by_review", "types_covered"):
        table.add_row(f"curated: {key.replace('_', ' ')}", f"{c[key]:,}")
    for name, n in c["triplets_by_relation"].items():
        table.add_row(f"curated triplets {name}", f"{n:,}")
    for key, n in s["linked"].items():
        table.add_row(f"linked once: {key}", f"{n:,}")
    console.print(table)
    if s["edges"] == 0:
        console.print("the graph is empty: run `keqa kg import`")


@app.command()
def link(
    phrase: str = typer.Argument(..., help='A phrase as a question says it: "a game", "pillows", "for brushing teeth".'),
    relation: str = typer.Option(None, "--relation", "-r", help="Link as a knowledge clause of this relation "
                                 "(UsedFor, IsA, ...): the curated graph's clause and its types."),
    as_json: bool = typer.Option(False, "--json", help="Print JSON."),
) -> None:
    """Show how a phrase links: its entity (exact, lemma, spelling or meaning, and how sure), the object
    categories it names (one by name, a generic noun's set, or none) and, with -r, its curated clause."""
    from keqa.kg import linking

    with connect() as conn:
        if relation is not None and conn.execute("SELECT keqa.kg_relation(%s)", (relation,)).fetchone()[0] is None:
            raise BadInput(f"unknown relation {relation!r}", hint="e.g. UsedFor, IsA, AtLocation, CapableOf")
        found = linking.link(conn, phrase, relation)
    if as_json:
        typer.echo(json.dumps(found, indent=2))
        return
    e = found["entity"]
    if e is None:
        console.print("knowledge-graph entity: (none close)", highlight=False, soft_wrap=True)
    else:
        sure = "" if e["how"] in ("exact", "lemma") else f", similarity {e['similarity']:.2f}"
        console.print(f"knowledge-graph entity: {e['entity']} ({e['how']}: {e['label']!r}{sure})", highlight=False, soft_wrap=True)
    c = found["categories"]
    named = ", ".join(c["categories"]) or "(none)"
    console.print(f"object categories:      {named}" + (f" ({c['how']})" if c["how"] else ""), highlight=False, soft_wrap=True)
    if relation is not None:
        console.print(f"curated {found['clause']['relation']}:{' ' * max(1, 15 - len(found['clause']['relation']))}"
                      + (", ".join(found["clause"]["categories"]) or "(none)"), highlight=False, soft_wrap=True)
    if not found["meaning_available"]:
        console.print("[dim]this database has no pgvector: nothing links by meaning[/dim]")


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


curate_app = typer.Typer(help="The curated K-EQA graph: the reviewed knowledge clauses questions use.",
                         no_args_is_help=True)
app.add_typer(curate_app, name="curate")


@curate_app.command("propose")
def curate_propose(out: Path = typer.Option(..., "--out", "-o", help="The TSV to write the candidates to.")) -> None:
    """Write the candidate clauses the rules propose from the imported graph, as review rows."""
    from keqa.kg import curate

    from keqa.paths import writable_file

    writable_file(out, "--out")
    from keqa.scenes.loader import load_facts

    ensure_schema()
    with connect() as conn:
        with conn.transaction():
            load_facts(conn)    # which types are structural (walls, floor): never a question's objects
        candidates = curate.propose(conn)
    curate.write_candidates(candidates, out)
    console.print(f"{len(candidates):,} candidate clauses, "
                  f"{sum(len(c.categories) for c in candidates):,} (type, clause) pairs -> {out}")


@curate_app.command("load")
def curate_load() -> None:
    """Reload the shipped review (keqa/kg/curated/clauses.tsv) into the database."""
    from keqa.kg import curate

    ensure_schema()
    with connect() as conn:
        with conn.transaction():
            c = curate.load(conn)
    console.print(f"{c['clauses_kept']:,} of {c['clauses_reviewed']:,} clauses kept; {c['triplets']:,} triplets")


@curate_app.command("show")
def curate_show(
    phrase: str = typer.Argument(..., help='A clause as a question says it: "cut food".'),
    relation: str = typer.Option(None, "--relation", "-r", help="Only this relation (UsedFor, IsA, ...)."),
) -> None:
    """The reviewed clauses a phrase matches: verdict, reason, and the types kept."""
    with connect() as conn:
        rows = conn.execute("""
            SELECT r.name, k.entity, k.verdict, coalesce(k.phrase, k.proposed_phrase),
                   array_to_string(k.categories, ', '), array_to_string(k.proposed_categories, ', '), k.reason
              FROM keqa.kg_curated_clauses k JOIN keqa.kg_relations r USING (relation)
             WHERE (k.phrase_norm = keqa.normalize_phrase(%s) OR k.phrase_key = keqa.phrase_key(%s)
                    OR k.entity = keqa.word_to_knowledge_graph_entity(%s))
               AND (%s::text IS NULL OR r.name = %s)
             ORDER BY 1, 2""", (phrase, phrase, phrase, relation, relation)).fetchall()
    if not rows:
        console.print(f"no reviewed clause matches {phrase!r}")
        raise typer.Exit(1)
    for name, entity, verdict, said, cats, proposed, reason in rows:
        console.print(f"[bold]{name}[/bold] {said!r} ({entity}): {verdict} - {reason}")
        console.print(f"  types: {cats if verdict == 'keep' else '-'}   (ConceptNet proposed: {proposed})")
