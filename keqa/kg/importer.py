"""``keqa kg import``: the three ConceptNet subsets (or an RDF file) into the knowledge graph.

One transaction replaces the graph, so an interrupted import leaves the old one whole:
edges are normalised (keqa.kg.conceptnet), filtered for wrong senses (keqa.kg.senses), merged
across sources (weights and sources kept), linked to the AI2-THOR categories through the alias
table, closed under IsA (3 hops), and restricted like the paper to the edges that touch a type
directly or through its IsA chain; the reviewed clauses (keqa.kg.curate) give the curated
graph questions use. Object categories are updated in place, never dropped: scene
tables refer to them.
"""

from __future__ import annotations

import time
from collections import Counter
from dataclasses import dataclass, field
from typing import Iterable

from psycopg import sql
from tqdm import tqdm

from keqa.errors import BadInput
from keqa.kg import conceptnet, curate, senses
from keqa.kg.conceptnet import RawEdge

MAX_ISA_HOPS = 3

# Relations that state knowledge about an object, not about its word (Synonym, FormOf, HasContext
# and the like): the K-EQA graph keeps only these.
KNOWLEDGE_RELATIONS = ("IsA", "UsedFor", "AtLocation", "CapableOf", "HasProperty", "ReceivesAction",
                       "PartOf", "HasA", "MadeOf", "LocatedNear", "CreatedBy")


@dataclass
class ImportReport:
    read: Counter = field(default_factory=Counter)        # raw edges per source
    rejected: Counter = field(default_factory=Counter)    # wrong-sense edges per source
    self_loops: int = 0
    entities: int = 0
    edges: int = 0
    restricted_edges: int = 0
    categories: int = 0
    linked_categories: int = 0
    closure_rows: int = 0
    curated: dict = field(default_factory=dict)     # keqa.kg.curate.curated_counts
    seconds: float = 0.0


def _object_forms(categories: list[conceptnet.CategoryForms]):
    """(category, form, kind) for every word that names a category, kinds name/synonym/fallback."""
    for c in categories:
        yield c.category, c.label, "name"
        yield c.category, conceptnet.camel_words(c.category), "name"
        yield c.category, c.category.lower(), "name"
        for s in c.synonyms:
            yield c.category, s, "synonym"
        for f in c.fallbacks:
            if (c.category, f) not in senses.NOT_A_KIND_OF:
                yield c.category, f, "fallback"


MIN_SHARE = 0.1  # an import keeping under this share of the graph's edges must be asked for (replace=True)


def import_graph(conn, edges: Iterable[RawEdge] | None = None, *, sources=conceptnet.SOURCES,
                 progress: bool = True, replace: bool = False) -> ImportReport:
    """Replace the knowledge graph with ``edges`` (default: the ConceptNet subsets ``sources``).
    An import that would leave no edges, or under MIN_SHARE of the edges there are, is refused
    (BadInput) unless ``replace``: an empty or foreign file must not wipe the graph."""
    started = time.perf_counter()
    report = ImportReport()
    categories = conceptnet.read_categories()
    forms = sorted(set(_object_forms(categories)))
    object_entities = {conceptnet.term_uri(form) for _, form, _ in forms}

    if edges is None:
        edges = conceptnet.read_sources(sources)
    accepted, rejected = [], []
    for e in tqdm(edges, desc="reading ConceptNet edges", unit=" edges", disable=not progress,
                  mininterval=0.5):
        report.read[e.source] += 1
        head, tail = e.head, e.tail
        if head == tail:
            report.self_loops += 1
            continue
        if conceptnet.relation_name(e.relation) in conceptnet.SYMMETRIC and tail < head:
            head, tail = tail, head
        reason = senses.wrong_sense(head, e.relation, tail, object_entities,
                                    *((e.head_sense, e.tail_sense) if head == e.head else (e.tail_sense, e.head_sense)))
        if reason:
            report.rejected[e.source] += 1
            rejected.append((head, e.relation, tail, e.source, reason))
            continue
        accepted.append((head, e.relation, tail, e.source, e.dataset, e.weight, e.license, e.surface_text))
    if not replace:
        _refuse_shrinking(conn, len(accepted))

    with conn.transaction():
        _load(conn, accepted, rejected, categories, forms, progress)
        report.entities = _count(conn, "keqa.kg_entities")
        report.edges = _count(conn, "keqa.kg_edges")
        report.restricted_edges = _count(conn, "keqa.kg_edges", "restricted")
        report.categories = len(categories)
        report.linked_categories = conn.execute(
            "SELECT count(DISTINCT category) FROM keqa.category_entities").fetchone()[0]
        report.closure_rows = _count(conn, "keqa.category_isa_closure")
        report.curated = curate.load(conn) if curate.has_tables(conn) else {}
    report.seconds = time.perf_counter() - started
    return report


def _refuse_shrinking(conn, new: int) -> None:
    old = _count(conn, "keqa.kg_edges")
    hint = "pass --replace (replace=True) to import it anyway"
    if new == 0:
        raise BadInput(f"the import would leave the knowledge graph with 0 edges (it has {old:,}): "
                       "the input holds no ConceptNet edges", hint=hint)
    if new < MIN_SHARE * old:
        raise BadInput(f"the import would leave the knowledge graph with {new:,} edges, under a tenth of "
                       f"the {old:,} it has", hint=hint)


def _count(conn, table: str, where: str | None = None) -> int:
    query = sql.SQL("SELECT count(*) FROM {}").format(sql.Identifier(*table.split(".")))
    if where:
        query += sql.SQL(" WHERE {}").format(sql.SQL(where))
    return conn.execute(query).fetchone()[0]


def _steps(progress: bool, total: int):
    return tqdm(total=total, desc="building the knowledge graph", unit=" steps", disable=not progress)


def _load(conn, accepted, rejected, categories, forms, progress) -> None:
    bar = _steps(progress, 9)
    conn.execute("""
        CREATE TEMP TABLE staged_edges (head text, relation text, tail text, source text, dataset text,
                                        weight real, license text, surface_text text) ON COMMIT DROP""")
    with conn.cursor().copy("COPY staged_edges FROM STDIN") as copy:
        for row in accepted:
            copy.write_row(row)
    bar.update()

    # Clear the old graph. Categories stay (scenes refer to them); their links are rebuilt.
    conn.execute("""
        TRUNCATE keqa.category_isa_closure, keqa.category_entities, keqa.kg_edge_sources,
                 keqa.kg_rejected_edges""")
    conn.execute("UPDATE keqa.object_categories SET entity = NULL WHERE entity IS NOT NULL")
    conn.execute("DELETE FROM keqa.kg_edges")
    conn.execute("DELETE FROM keqa.kg_entities")
    with conn.cursor() as cur:
        cur.executemany(
            "INSERT INTO keqa.kg_relations (relation, name, is_symmetric) VALUES (%s, %s, %s) "
            "ON CONFLICT (relation) DO UPDATE SET is_symmetric = EXCLUDED.is_symmetric",
            [(f"/r/{name}", name, name in conceptnet.SYMMETRIC) for name in conceptnet.RELATIONS])
    bar.update()

    conn.execute("""
        INSERT INTO keqa.kg_entities (entity, label)
        SELECT entity, replace(substr(entity, 7), '_', ' ')
          FROM (SELECT head AS entity FROM staged_edges UNION SELECT tail FROM staged_edges) ends""")
    conn.execute("""
        INSERT INTO keqa.kg_edges (head, relation, tail, weight)
        SELECT head, relation, tail, max(coalesce(weight, 1.0))
          FROM staged_edges GROUP BY head, relation, tail""")
    conn.execute("""
        INSERT INTO keqa.kg_edge_sources (edge_id, source, dataset, weight, license, surface_text)
        SELECT e.edge_id, s.source, min(s.dataset), max(s.weight), min(s.license), min(s.surface_text)
          FROM staged_edges s
          JOIN keqa.kg_edges e ON e.head = s.head AND e.relation = s.relation AND e.tail = s.tail
         GROUP BY e.edge_id, s.source""")
    bar.update()
    with conn.cursor().copy("COPY keqa.kg_rejected_edges (head, relation, tail, source, reason) FROM STDIN") as copy:
        for row in sorted({r[:4]: r for r in rejected}.values()):
            copy.write_row(row)
    bar.update()

    _load_categories(conn, categories, forms)
    bar.update()
    _close_isa(conn)
    bar.update()
    conn.execute("""
        UPDATE keqa.kg_edges e SET restricted = true
         WHERE e.relation = ANY(%s)
           AND (e.head IN (SELECT ancestor FROM keqa.category_isa_closure)
                OR e.tail IN (SELECT entity FROM keqa.category_entities))""",
                 ([f"/r/{r}" for r in KNOWLEDGE_RELATIONS],))
    bar.update()
    conn.execute("""
        UPDATE keqa.kg_entities n SET degree = d.degree
          FROM (SELECT entity, count(*) AS degree
                  FROM (SELECT head AS entity FROM keqa.kg_edges UNION ALL SELECT tail FROM keqa.kg_edges) ends
                 GROUP BY entity) d
         WHERE d.entity = n.entity""")
    bar.update()
    # Word linking compares stems computed by the extension itself, so data and queries agree.
    conn.execute("UPDATE keqa.kg_entities SET match_key = keqa.phrase_key(label)"
                 + (", lemma_key = keqa.lemma_key(label)" if curate.has_lemma_keys(conn) else ""))
    conn.execute("ANALYZE keqa.kg_entities")
    conn.execute("ANALYZE keqa.kg_edges")
    bar.update()
    bar.close()


def _load_categories(conn, categories, forms) -> None:
    with conn.cursor() as cur:
        cur.executemany(
            "INSERT INTO keqa.object_categories (category, label) VALUES (%s, %s) "
            "ON CONFLICT (category) DO UPDATE SET label = EXCLUDED.label",
            [(c.category, c.label) for c in categories])
        cur.execute("DELETE FROM keqa.category_forms")
        cur.executemany(
            """INSERT INTO keqa.category_forms (category, form, kind, match_key)
               SELECT %(category)s, f, %(kind)s, keqa.phrase_key(f)
                 FROM keqa.normalize_phrase(%(form)s) AS f WHERE f IS NOT NULL
               ON CONFLICT (category, form) DO NOTHING""",
            [{"category": c, "form": f, "kind": k} for c, f, k in forms])
        links = []
        for c, form, kind in forms:
            links.append((c, conceptnet.term_uri(form), "fallback" if kind == "fallback" else "exact"))
        cur.executemany(
            """INSERT INTO keqa.category_entities (category, entity, kind)
               SELECT %s, entity, %s FROM keqa.kg_entities WHERE entity = %s
               ON CONFLICT (category, entity) DO UPDATE
                 SET kind = least(keqa.category_entities.kind, EXCLUDED.kind)""",
            [(c, kind, uri) for c, uri, kind in links])
        # A category's main entity: the first of its names and synonyms that ConceptNet has.
        main = {}
        for c in categories:
            for form in (c.label, *c.synonyms):
                main.setdefault(c.category, []).append(conceptnet.term_uri(form))
        cur.executemany(
            """UPDATE keqa.object_categories SET entity = (
                   SELECT e.entity FROM unnest(%s::text[]) WITH ORDINALITY AS f(entity, n)
                     JOIN keqa.kg_entities e ON e.entity = f.entity ORDER BY f.n LIMIT 1)
                WHERE category = %s""",
            [(uris, c) for c, uris in main.items()])


def _close_isa(conn) -> None:
    """Breadth first, one hop at a time, so each (category, ancestor) keeps its shortest chain.

    A head-noun fallback ("lamp" for DeskLamp) stands one IsA hop above the type; where ConceptNet
    has the real edge (basketball IsA ball) that chain is kept instead.
    """
    conn.execute("""
        INSERT INTO keqa.category_isa_closure (category, ancestor, hops, path)
        SELECT category, entity, 0, ARRAY[entity] FROM keqa.category_entities WHERE kind = 'exact'""")
    for hops in range(1, MAX_ISA_HOPS + 1):
        conn.execute("""
            INSERT INTO keqa.category_isa_closure (category, ancestor, hops, path)
            SELECT DISTINCT ON (c.category, e.tail) c.category, e.tail, %(hops)s, c.path || e.tail
              FROM keqa.category_isa_closure c
              JOIN keqa.kg_edges e ON e.head = c.ancestor AND e.relation = '/r/IsA'
             WHERE c.hops = %(hops)s - 1
             ORDER BY c.category, e.tail, c.path
            ON CONFLICT (category, ancestor) DO NOTHING""", {"hops": hops})
        if hops == 1:
            conn.execute("""
                INSERT INTO keqa.category_isa_closure (category, ancestor, hops, path)
                SELECT category, entity, 1, ARRAY[entity] FROM keqa.category_entities WHERE kind = 'fallback'
                ON CONFLICT (category, ancestor) DO NOTHING""")
