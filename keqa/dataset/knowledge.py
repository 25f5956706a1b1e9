"""The knowledge clauses questions may use, and which object types each one selects.

The categories of a clause are worked out here in Python from the knowledge-graph tables (the
IsA closure and the K-EQA edges), not by the extension's look-up functions, so that the
generator's own evaluation is an independent check of the programs it writes.
"""

from __future__ import annotations

import re
from collections import defaultdict
from dataclasses import dataclass

from keqa.dataset.grammar import Grammar
from keqa.dataset.trees import Knowledge

# A phrase a question can quote: a few plain words, no pronouns or placeholders of crowd-sourced text.
_PLAIN = re.compile(r"^[a-z]+( [a-z]+){0,2}$")
_NOT_A_CLAUSE = {"you", "your", "i", "me", "my", "we", "us", "our", "someone", "something", "somebody",
                 "person", "people", "it", "they", "them", "he", "she", "thing", "things", "one", "be"}
# An IsA clause names a class ("a type of herb"); crowd-sourced IsA tails are often descriptions.
_NOT_A_CLASS = {"than", "of", "for", "with", "to", "in", "on", "very", "usually", "often", "most", "more",
                "less", "part", "kind", "type", "form", "way", "example", "not", "and", "or", "good", "bad",
                "better", "best"}


@dataclass
class KnowledgeBase:
    categories: dict[Knowledge, frozenset[str]]     # every usable clause -> the types it selects

    def clauses_for(self, possible: frozenset[str]) -> dict[Knowledge, frozenset[str]]:
        """Clauses that pick out some, but not all, of the types possible in a room type, with them."""
        out = {}
        for clause, cats in self.categories.items():
            hit = cats & possible
            if hit and hit != possible:
                out[clause] = hit
        return out


# Relations whose tail is a thing ("part of a car", "found in a kitchen"), and one whose tail is a
# quality ("that is sharp").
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


def _reads_well(relation: str, phrase: str) -> bool:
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


def load_knowledge(conn, grammar: Grammar) -> KnowledgeBase:
    relations = list(grammar.knowledge)
    max_hops = {r: grammar.hops(r) for r in relations}
    structural = {c for (c,) in conn.execute("SELECT category FROM keqa.object_categories WHERE structural")}
    selects: dict[tuple[str, str], set[str]] = defaultdict(set)
    labels: dict[str, str] = {}
    rows = conn.execute("""
        SELECT r.name, k.entity2, t.label, c.category, c.hops
          FROM keqa.knowledge_graph_relations k
          JOIN keqa.kg_relations r ON r.relation = k.relation
          JOIN keqa.category_isa_closure c ON c.ancestor = k.entity1
          JOIN keqa.kg_entities t ON t.entity = k.entity2
         WHERE r.name = ANY(%s)""", (relations,))
    for relation, entity, label, category, hops in rows:
        # max_hops counts the chain's edges: the closure's IsA hops plus the final edge.
        if hops + 1 <= max_hops[relation] and category not in structural:
            selects[(relation, entity)].add(category)
            labels[entity] = label
    candidates = {(r, e) for (r, e) in selects if _reads_well(r, labels[e])}
    # A question quotes the label; the program turns it back into the entity. Keep the clauses
    # whose label comes back to their own entity.
    entities = sorted({e for _, e in candidates})
    back = dict(conn.execute(
        "SELECT e, keqa.word_to_knowledge_graph_entity(l) FROM unnest(%s::text[], %s::text[]) AS u(e, l)",
        (entities, [labels[e] for e in entities])).fetchall())
    return KnowledgeBase({
        Knowledge(r, e, labels[e], max_hops[r]): frozenset(selects[(r, e)])
        for (r, e) in sorted(candidates) if back.get(e) == e})
