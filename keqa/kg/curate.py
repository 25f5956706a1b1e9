"""The curated K-EQA knowledge graph: the knowledge clauses questions may use, reviewed.

The paper filtered ConceptNet by hand down to 7,451 triplets. keqa does the same in two steps:

1. ``propose``: rules over the imported graph list candidate clauses (relation, entity) with the
   object types ConceptNet says they select, a type's own edges or through its IsA chain, and
   the evidence (sources, weights, chains). The rules keep phrases a question can quote: a few
   plain words, no pronouns, nouns where the relation wants a thing, adjectives for properties,
   participles for "can be ...".
2. A review, recorded in ``curated/clauses.tsv`` beside this file, one row per candidate clause:
   kept or dropped and why, the phrase as a person says it in the clause's frame, and the types a
   person would include (ConceptNet's proposal corrected both ways: wrong types out, missing ones
   in).

``load`` writes the review into ``keqa.kg_curated_clauses`` and the triplets it keeps into
``keqa.knowledge_graph_curated`` (migration 0013), which the extension's ``objects_with`` reads.
"""

from __future__ import annotations

import csv
import re
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

from keqa.errors import BadInput

CLAUSES_FILE = Path(__file__).parent / "curated" / "clauses.tsv"
CLAUSE_COLUMNS = ("relation", "entity", "proposed_phrase", "proposed_categories", "evidence",
                  "verdict", "phrase", "categories", "reason")

# Relations a clause may use, and the longest chain (edges) through which a type is proposed:
# IsA follows type-of chains ("basketball IsA ball IsA game equipment"); the others are a type's
# own knowledge (ConceptNet's statements about a class hold for some of its members only).
CLAUSE_RELATIONS = {"UsedFor": 1, "IsA": 3, "AtLocation": 1, "CapableOf": 1, "HasProperty": 1,
                    "ReceivesAction": 1, "PartOf": 1, "HasA": 1, "MadeOf": 1}

# A phrase a question can quote: a few plain words, no pronouns or placeholders of crowd-sourced text.
_PLAIN = re.compile(r"^[a-z]+( [a-z]+){0,2}$")
_NOT_A_CLAUSE = {"you", "your", "i", "me", "my", "we", "us", "our", "someone", "something", "somebody",
                 "person", "people", "it", "they", "them", "he", "she", "thing", "things", "one", "be"}
# An IsA clause names a class ("a type of herb"); crowd-sourced IsA tails are often descriptions.
_NOT_A_CLASS = {"than", "of", "for", "with", "to", "in", "on", "very", "usually", "often", "most", "more",
                "less", "part", "kind", "type", "form", "way", "example", "not", "and", "or", "good", "bad",
                "better", "best"}
# Relations whose tail is a thing ("part of a car", "found in a kitchen").
_NOUN_PHRASE_TAILS = {"IsA", "AtLocation", "PartOf", "HasA", "MadeOf"}


def _names_a_thing(phrase: str) -> bool:
    """English words ending in a noun, not starting with a verb: "a type of herb", "has a handle",
    not cn100k's "useful", "frequently", "db context", "poreous" or "has a write knowledge"."""
    from lemminflect import getAllLemmas

    words = phrase.split()
    readings = [getAllLemmas(w) for w in words]
    if not all(readings) or "NOUN" not in readings[-1]:
        return False
    return len(words) == 1 or set(readings[0]) != {"VERB"}


def _names_a_quality(phrase: str) -> bool:
    """An adjective or a participle last: "sharp", "broken", not "interest"."""
    from lemminflect import getAllLemmas

    last = phrase.split()[-1]
    readings = getAllLemmas(last)
    return "ADJ" in readings or last not in readings.get("VERB", (last,))


def reads_well(relation: str, phrase: str) -> bool:
    """The proposing rules: could a question quote this phrase in this relation's frame?"""
    if not _PLAIN.match(phrase) or set(phrase.split()) & _NOT_A_CLAUSE:
        return False
    if relation == "IsA" and set(phrase.split()) & _NOT_A_CLASS:
        return False
    if relation in _NOUN_PHRASE_TAILS and not _names_a_thing(phrase):
        return False
    if relation == "HasProperty":
        return _names_a_quality(phrase)
    if relation == "ReceivesAction":  # "can be {x}" needs a participle: "eaten", not cn100k's "eat"
        from lemminflect import getInflection, getLemma

        first = phrase.split()[0]
        lemma = (getLemma(first, upos="VERB") or (first,))[0]
        return first in (getInflection(lemma, tag="VBN") or ())
    return True


@dataclass
class Candidate:
    relation: str
    entity: str
    phrase: str
    categories: dict[str, str]     # category -> how ConceptNet says so ("Knife: knife -UsedFor-> cut food")
    sources: set[str]
    max_weight: float

    @property
    def evidence(self) -> str:
        return f"sources={','.join(sorted(self.sources))}; weight={self.max_weight:g}; " + \
            " | ".join(self.categories[c] for c in sorted(self.categories))


def propose(conn) -> list[Candidate]:
    """Candidate clauses from the imported graph, with the types ConceptNet says each selects."""
    structural = {c for (c,) in conn.execute("SELECT category FROM keqa.object_categories WHERE structural")}
    found: dict[tuple[str, str], Candidate] = {}
    rows = conn.execute("""
        SELECT r.name, k.entity2, t.label, c.category, c.hops,
               array(SELECT e.label FROM unnest(c.path) WITH ORDINALITY AS p(entity, n)
                       JOIN keqa.kg_entities e ON e.entity = p.entity ORDER BY p.n),
               array(SELECT DISTINCT s.source FROM keqa.kg_edges g JOIN keqa.kg_edge_sources s USING (edge_id)
                      WHERE g.head = k.entity1 AND g.relation = k.relation AND g.tail = k.entity2),
               k.weight
          FROM keqa.knowledge_graph_relations k
          JOIN keqa.kg_relations r ON r.relation = k.relation
          JOIN keqa.category_isa_closure c ON c.ancestor = k.entity1
          JOIN keqa.kg_entities t ON t.entity = k.entity2
         WHERE r.name = ANY(%s)
         ORDER BY r.name, k.entity2, c.category, c.hops""", (list(CLAUSE_RELATIONS),))
    for relation, entity, label, category, hops, path, sources, weight in rows:
        if hops + 1 > CLAUSE_RELATIONS[relation] or category in structural:
            continue
        cand = found.setdefault((relation, entity), Candidate(relation, entity, label, {}, set(), 0.0))
        if category not in cand.categories:
            cand.categories[category] = f"{category}: {' -IsA-> '.join(path)} -{relation}-> {label}"
        cand.sources.update(sources)
        cand.max_weight = max(cand.max_weight, float(weight))
    candidates = [c for c in found.values() if reads_well(c.relation, c.phrase)]
    # A question quotes the label and the program links it back: keep the clauses whose label
    # comes back to their own entity.
    entities = sorted({c.entity for c in candidates})
    labels = {c.entity: c.phrase for c in candidates}
    back = dict(conn.execute(
        "SELECT e, keqa.word_to_knowledge_graph_entity(l) FROM unnest(%s::text[], %s::text[]) AS u(e, l)",
        (entities, [labels[e] for e in entities])).fetchall())
    return sorted((c for c in candidates if back.get(c.entity) == c.entity), key=lambda c: (c.relation, c.entity))


# -- the review --------------------------------------------------------------------------------

@dataclass(frozen=True)
class Clause:
    relation: str
    entity: str
    verdict: str                   # 'keep' | 'drop'
    phrase: str                    # as a question says it in the relation's frame
    categories: tuple[str, ...]    # the types a person would include (kept clauses)
    proposed_phrase: str
    proposed_categories: tuple[str, ...]
    reason: str


def read_clauses(path: Path = CLAUSES_FILE) -> list[Clause]:
    """The recorded review; a malformed row is an error that names its line."""
    if not path.exists():
        raise BadInput(f"no curated clauses at {path}", hint="the review ships with keqa (keqa/kg/curated/)")
    out = []
    with open(path, encoding="utf-8", newline="") as f:
        reader = csv.DictReader(f, delimiter="\t", quoting=csv.QUOTE_NONE)
        if tuple(reader.fieldnames or ()) != CLAUSE_COLUMNS:
            raise BadInput(f"{path}: columns must be {', '.join(CLAUSE_COLUMNS)}")
        for n, row in enumerate(reader, start=2):
            verdict = row["verdict"]
            if verdict not in ("keep", "drop") or row["relation"] not in CLAUSE_RELATIONS or not row["reason"]:
                raise BadInput(f"{path}:{n}: a row needs a known relation, verdict keep|drop and a reason")
            cats = tuple(c for c in row["categories"].split("|") if c)
            if verdict == "keep" and (not cats or not row["phrase"]):
                raise BadInput(f"{path}:{n}: a kept clause needs its phrase and its categories")
            out.append(Clause(row["relation"], row["entity"], verdict, row["phrase"], cats,
                              row["proposed_phrase"], tuple(c for c in row["proposed_categories"].split("|") if c),
                              row["reason"]))
    return out


def write_candidates(candidates: list[Candidate], path: Path) -> None:
    """The candidates as review rows, with ConceptNet's proposal as the default answer."""
    with open(path, "w", encoding="utf-8", newline="") as f:
        f.write("\t".join(CLAUSE_COLUMNS) + "\n")
        for c in candidates:
            cats = "|".join(sorted(c.categories))
            f.write("\t".join((c.relation, c.entity, c.phrase, cats, c.evidence.replace("\t", " "),
                               "", c.phrase, cats, "")) + "\n")


def load(conn, clauses: list[Clause] | None = None) -> dict:
    """Replace the curated graph with the review (one transaction, the caller's)."""
    clauses = read_clauses() if clauses is None else clauses
    known = {c for (c,) in conn.execute("SELECT category FROM keqa.object_categories")}
    relations = dict(conn.execute("SELECT name, relation FROM keqa.kg_relations"))
    unknown = sorted({c for cl in clauses for c in cl.categories} - known)
    if unknown:
        raise BadInput(f"curated clauses name unknown object types: {', '.join(unknown[:5])}")
    conn.execute("DELETE FROM keqa.knowledge_graph_curated")
    conn.execute("DELETE FROM keqa.kg_curated_clauses")
    with conn.cursor().copy("""COPY keqa.kg_curated_clauses (relation, entity, verdict, phrase, categories,
            proposed_phrase, proposed_categories, reason) FROM STDIN""") as copy:
        for cl in clauses:
            copy.write_row((relations[cl.relation], cl.entity, cl.verdict, cl.phrase or None, list(cl.categories),
                            cl.proposed_phrase, list(cl.proposed_categories), cl.reason))
    conn.execute("""UPDATE keqa.kg_curated_clauses
                       SET phrase_norm = keqa.normalize_phrase(phrase), phrase_key = keqa.phrase_key(phrase)
                     WHERE verdict = 'keep'""")
    if has_lemma_keys(conn):
        conn.execute("UPDATE keqa.kg_curated_clauses SET lemma_key = keqa.lemma_key(phrase) WHERE verdict = 'keep'")
    # A question's phrase must say one clause: two kept clauses of a relation never share it.
    clash = conn.execute("""
        SELECT r.name, k.phrase_norm, array_agg(k.entity ORDER BY k.entity)
          FROM keqa.kg_curated_clauses k JOIN keqa.kg_relations r USING (relation)
         WHERE k.verdict = 'keep' GROUP BY 1, 2 HAVING count(*) > 1 ORDER BY 1, 2 LIMIT 1""").fetchone()
    if clash:
        raise BadInput(f"curated phrase {clash[1]!r} ({clash[0]}) is kept for several entities: "
                       f"{', '.join(clash[2])}", hint="keep one of them, drop the others as duplicates")
    conn.execute("""
        INSERT INTO keqa.knowledge_graph_curated (category, relation, entity, phrase, origin)
        SELECT c.category, k.relation, k.entity, k.phrase,
               CASE WHEN c.category = ANY(k.proposed_categories) THEN 'conceptnet' ELSE 'review' END
          FROM keqa.kg_curated_clauses k, unnest(k.categories) AS c(category)
         WHERE k.verdict = 'keep'""")
    link_phrases(conn)
    return curated_counts(conn)


def _has_table(conn, name: str) -> bool:
    return conn.execute("SELECT to_regclass(%s) IS NOT NULL", (f"keqa.{name}",)).fetchone()[0]


def has_linked(conn) -> bool:
    """Whether the schema keeps linked phrases (migration 0025)."""
    return _has_table(conn, "linked_names")


def link_phrases(conn) -> int | None:
    """Keep what the graph's phrases link to (keqa.link_phrases): how many rows; None where the
    schema is older and keeps none."""
    return conn.execute("SELECT keqa.link_phrases()").fetchone()[0] if has_linked(conn) else None


def linked_counts(conn) -> dict:
    """How many names and clauses are kept linked (0 after a change to the graph, until an import)."""
    if not has_linked(conn):
        return {}
    return {"names": conn.execute("SELECT count(*) FROM keqa.linked_names").fetchone()[0],
            "clauses": conn.execute("SELECT count(*) FROM keqa.linked_clauses").fetchone()[0]}


def has_tables(conn) -> bool:
    """Whether the schema has the curated graph (migration 0013): an import at an older step has none."""
    return _has_table(conn, "kg_curated_clauses")


def has_lemma_keys(conn) -> bool:
    """Whether the schema has the lemma keys of linking by form (migration 0020)."""
    return conn.execute("SELECT EXISTS (SELECT FROM information_schema.columns WHERE table_schema = 'keqa' "
                        "AND table_name = 'kg_curated_clauses' AND column_name = 'lemma_key')").fetchone()[0]


def load_if_missing(conn) -> dict | None:
    """After an upgrade to 0013: a database that holds a knowledge graph but no review yet gets it."""
    if not has_tables(conn) or conn.execute("SELECT EXISTS (SELECT 1 FROM keqa.kg_curated_clauses)").fetchone()[0] \
            or not conn.execute("SELECT EXISTS (SELECT 1 FROM keqa.kg_edges)").fetchone()[0]:
        return None
    with conn.transaction():
        return load(conn)


def curated_counts(conn) -> dict:
    by_verdict = dict(conn.execute("SELECT verdict, count(*) FROM keqa.kg_curated_clauses GROUP BY 1"))
    by_origin = dict(conn.execute("SELECT origin, count(*) FROM keqa.knowledge_graph_curated GROUP BY 1"))
    by_relation = defaultdict(int)
    for name, n in conn.execute("""SELECT r.name, count(*) FROM keqa.knowledge_graph_curated g
                                     JOIN keqa.kg_relations r USING (relation) GROUP BY 1 ORDER BY 2 DESC"""):
        by_relation[name] = n
    return {"clauses_reviewed": sum(by_verdict.values()), "clauses_kept": by_verdict.get("keep", 0),
            "clauses_dropped": by_verdict.get("drop", 0), "triplets": sum(by_origin.values()),
            "triplets_from_conceptnet": by_origin.get("conceptnet", 0),
            "triplets_added_by_review": by_origin.get("review", 0),
            "triplets_by_relation": dict(by_relation),
            "types_covered": conn.execute(
                "SELECT count(DISTINCT category) FROM keqa.knowledge_graph_curated").fetchone()[0]}
