"""The knowledge clauses questions may use, and which object types each one selects.

They are the curated K-EQA graph's kept clauses (keqa.kg.curate: rules proposed them from
ConceptNet, a review decided them), read here from its tables in Python, not through the
extension's look-up functions, so that the generator's own evaluation is an independent check of
the programs it writes.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass

from keqa.dataset.grammar import Grammar
from keqa.dataset.trees import Knowledge
from keqa.errors import BadInput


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


def load_knowledge(conn, grammar: Grammar) -> KnowledgeBase:
    relations = list(grammar.knowledge)
    selects: dict[tuple[str, str, str], set[str]] = defaultdict(set)
    for relation, entity, phrase, category in conn.execute("""
            SELECT r.name, g.entity, g.phrase, g.category
              FROM keqa.knowledge_graph_curated g
              JOIN keqa.kg_relations r USING (relation)
              JOIN keqa.object_categories c USING (category)
             WHERE r.name = ANY(%s) AND NOT c.structural""", (relations,)):
        selects[(relation, entity, phrase)].add(category)
    if not selects:
        raise BadInput("the curated knowledge graph is empty", hint="run `keqa kg import` (it loads the review too)")
    return KnowledgeBase({Knowledge(r, e, p, grammar.hops(r)): frozenset(cats)
                          for (r, e, p), cats in sorted(selects.items())})
