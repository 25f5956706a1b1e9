"""The similarity floor of linking by meaning (keqa.meaning_floor), chosen on the graph's own phrases.

    python bench/bench_meaning_floor.py [--json]       (a database with the knowledge graph imported)

Two kinds of pairs come from the review of the curated graph, none from a robustness set:
- the same meaning: a kept clause's phrase as the review says it and ConceptNet's label of its
  entity, where they differ ("making phone calls" / "call", "toasting bread" / "making toast");
- different meanings: a kept clause and the nearest (in meaning) kept clause of the same relation
  that selects none of the same types ("cut food" / "drinking coffee").
The rule: the floor is the least similarity, in hundredths, that no pair of different meanings
reaches: on the graph's phrases, linking by meaning then makes no false match. The script prints
the floor the rule gives, what share of same-meaning pairs it keeps, and the floor keqa has.
"""

from __future__ import annotations

import argparse
import json
import math

import numpy as np

from keqa.db import connect
from keqa.kg import meaning


def pairs(conn) -> tuple[list[float], list[float]]:
    clauses = conn.execute(
        """SELECT relation, phrase_norm, keqa.normalize_phrase(proposed_phrase), categories
             FROM keqa.kg_curated_clauses WHERE verdict = 'keep' ORDER BY relation, entity""").fetchall()
    phrases = sorted({c[1] for c in clauses} | {c[2] for c in clauses})
    vectors = dict(zip(phrases, meaning.encoder().encode(phrases, batch_size=meaning.BATCH,
                                                          normalize_embeddings=True, show_progress_bar=False)))
    sim = lambda a, b: float(vectors[a] @ vectors[b])  # noqa: E731
    same, different = [], []
    for relation, phrase, proposed, categories in clauses:
        if phrase != proposed:
            same.append(sim(phrase, proposed))
        others = [o for o in clauses if o[0] == relation and not set(o[3]) & set(categories)]
        if others:
            different.append(max(max(sim(phrase, o[1]), sim(phrase, o[2])) for o in others))
    return same, different


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    with connect() as conn:
        same, different = pairs(conn)
        current = conn.execute("SELECT keqa.meaning_floor()").fetchone()[0]
    floor = math.floor(max(different) * 100 + 1) / 100
    report = {"same_meaning_pairs": len(same), "different_meaning_pairs": len(different),
              "highest_different": round(max(different), 4), "rule_floor": floor,
              "same_kept_at_rule_floor": round(float(np.mean(np.array(same) >= floor)), 3),
              "keqa_floor": round(current, 4)}
    if args.json:
        print(json.dumps(report, indent=2))
        return
    print(f"{len(same)} same-meaning pairs, {len(different)} different-meaning pairs from the curated review")
    print(f"the nearest different meanings reach {max(different):.3f}: the rule's floor is {floor:.2f}, "
          f"which keeps {report['same_kept_at_rule_floor']:.1%} of the same-meaning pairs")
    print(f"keqa.meaning_floor() = {current:.2f}")


if __name__ == "__main__":
    main()
