"""How a phrase links, as `keqa kg link` shows it: the entity (and how, how sure), the categories it
names (and how), the curated clause of a relation. The rules are the extension's (sql/linking.sql);
this only embeds the phrase first, so that linking by meaning can be tried."""

from __future__ import annotations

from keqa.kg import meaning


def link(conn, phrase: str, relation: str | None = None) -> dict:
    has_meaning = meaning.available(conn)
    out = _link(conn, phrase, relation, has_meaning)
    if has_meaning and (out["entity"] is None or out.get("clause", {}).get("categories") == []) \
            and meaning.embed_phrase(conn, phrase):
        # no words link it (or its words name no clause): try again by meaning
        meaning.embed_graph(conn)
        out = _link(conn, phrase, relation, has_meaning)
    return out


def _link(conn, phrase: str, relation: str | None, has_meaning: bool) -> dict:
    row = conn.execute("SELECT entity, label, how, similarity FROM keqa.phrase_link(%s, %s)",
                       (phrase, relation)).fetchone()
    entity = None if row is None else {"entity": row[0], "label": row[1], "how": row[2],
                                       "similarity": round(float(row[3]), 4)}
    cats = conn.execute("SELECT category, how FROM keqa.phrase_categories(%s) ORDER BY 1", (phrase,)).fetchall()
    out = {"phrase": phrase, "entity": entity,
           "categories": {"how": cats[0][1] if cats else None, "categories": [c for c, _ in cats]},
           "meaning_available": has_meaning,
           "meaning_floor": round(float(conn.execute("SELECT keqa.meaning_floor()").fetchone()[0]), 4)}
    if relation is not None:
        name = conn.execute("SELECT name FROM keqa.kg_relations WHERE relation = keqa.kg_relation(%s)",
                            (relation,)).fetchone()[0]
        out["clause"] = {"relation": name, "categories": [c for (c,) in conn.execute(
            "SELECT keqa.curated_categories(%s, %s)", (relation, phrase))]}
    return out
