"""Counts that describe the imported knowledge graph (``keqa kg stats``)."""

from __future__ import annotations

from keqa.kg import curate


def graph_stats(conn) -> dict:
    one = lambda q: conn.execute(q).fetchone()[0]  # noqa: E731
    stats = {
        "entities": one("SELECT count(*) FROM keqa.kg_entities"),
        "edges": one("SELECT count(*) FROM keqa.kg_edges"),
        "keqa_graph_edges": one("SELECT count(*) FROM keqa.kg_edges WHERE restricted"),
        "keqa_graph_direct_edges": one("""
            SELECT count(*) FROM keqa.kg_edges e
             WHERE e.restricted AND (e.head IN (SELECT entity FROM keqa.category_entities)
                                     OR e.tail IN (SELECT entity FROM keqa.category_entities))"""),
        "rejected_wrong_sense": one("SELECT count(*) FROM (SELECT DISTINCT head, relation, tail FROM keqa.kg_rejected_edges) r"),
        "edges_by_source": dict(conn.execute(
            "SELECT source, count(*) FROM keqa.kg_edge_sources GROUP BY 1 ORDER BY 1").fetchall()),
        "edges_in_several_sources": one(
            "SELECT count(*) FROM (SELECT edge_id FROM keqa.kg_edge_sources GROUP BY 1 HAVING count(*) > 1) s"),
        "keqa_graph_by_relation": dict(conn.execute("""
            SELECT r.name, count(*) FROM keqa.kg_edges e JOIN keqa.kg_relations r USING (relation)
             WHERE e.restricted GROUP BY 1 ORDER BY 2 DESC, 1""").fetchall()),
        "categories": one("SELECT count(*) FROM keqa.object_categories"),
        "categories_linked_exact": one(
            "SELECT count(DISTINCT category) FROM keqa.category_entities WHERE kind = 'exact'"),
        "categories_linked_fallback_only": one("""
            SELECT count(*) FROM (SELECT category FROM keqa.category_entities GROUP BY 1
                                   HAVING bool_and(kind = 'fallback')) c"""),
        "categories_unlinked": one("""
            SELECT count(*) FROM keqa.object_categories c
             WHERE NOT EXISTS (SELECT 1 FROM keqa.category_entities e WHERE e.category = c.category)"""),
        "isa_closure_by_hops": {str(h): n for h, n in conn.execute(
            "SELECT hops, count(*) FROM keqa.category_isa_closure GROUP BY 1 ORDER BY 1")},
    }
    stats["curated"] = curate.curated_counts(conn) if curate.has_tables(conn) else {}
    stats["linked"] = curate.linked_counts(conn)
    return stats
