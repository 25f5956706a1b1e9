"""Benchmark of the knowledge graph: import time and look-up latencies.

    python bench/bench_kg.py [--phrases 1000] [--seed 0] [--json]

Works in a database of its own (keqa_bench) on the server keqa uses (the embedded one, or
KEQA_DATABASE_URL's), so the user's database is left alone. Prints:
- the wall time of `keqa kg import` (all three ConceptNet subsets, in one transaction);
- the median and p99 latency, per call, of keqa.word_to_knowledge_graph_entity over a sample of
  phrases (entity labels of the K-EQA graph as a question would say them: with articles, plurals,
  other case), and of a one-hop and a three-hop knowledge look-up
  (keqa.categories_with_knowledge with max_hops 1 and 3) over sampled (relation, entity) pairs.
Latency is measured from the client over the local socket, statements prepared, so it includes
the round trip a program pays.
"""

from __future__ import annotations

import argparse
import json
import random
import time

import inflect
import psycopg

from keqa.db import database_url, fresh_database, migrate
from latency import summary  # bench/latency.py, beside this script
from keqa.kg import importer


def timed(conn, query: str, args_list) -> list[float]:
    out = []
    for args in args_list:
        t = time.perf_counter()
        conn.execute(query, args, prepare=True).fetchall()
        out.append((time.perf_counter() - t) * 1000)
    return out


def as_question_says(label: str, rng: random.Random, engine) -> str:
    """An entity label the way a question may say it: with an article, in the plural, capitalised."""
    words = label.split(" ")
    plural = " ".join(words[:-1] + [engine.plural_noun(words[-1]) or words[-1]])
    return rng.choice([label, engine.a(label), f"the {label}", plural, f"The {label}", f"some {plural}"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--phrases", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    rng = random.Random(args.seed)
    engine = inflect.engine()

    url = fresh_database(database_url(), "keqa_bench")
    migrate.migrate(url)
    results = {}
    with psycopg.connect(url) as conn:
        t = time.perf_counter()
        report = importer.import_graph(conn, progress=False)
        results["kg_import_s"] = round(time.perf_counter() - t, 1)
        results["kg_edges"] = report.edges
        results["keqa_graph_edges"] = report.restricted_edges

        entities = conn.execute("""
            SELECT DISTINCT n.entity, n.label FROM keqa.kg_entities n
              JOIN keqa.kg_edges e ON n.entity IN (e.head, e.tail) WHERE e.restricted ORDER BY 1""").fetchall()
        sample = rng.sample(entities, min(args.phrases, len(entities)))
        phrases = [(as_question_says(label, rng, engine),) for _, label in sample]
        one_hop = conn.execute("""
            SELECT DISTINCT k.relation, k.entity2 FROM keqa.knowledge_graph_relations k
              JOIN keqa.category_isa_closure c ON c.ancestor = k.entity1 AND c.hops = 0 ORDER BY 1, 2""").fetchall()
        three_hop = conn.execute("""
            SELECT DISTINCT k.relation, k.entity2 FROM keqa.knowledge_graph_relations k
              JOIN keqa.category_isa_closure c ON c.ancestor = k.entity1 AND c.hops = 2 ORDER BY 1, 2""").fetchall()
        one_hop = rng.sample(one_hop, min(args.phrases, len(one_hop)))
        three_hop = rng.sample(three_hop, min(args.phrases, len(three_hop)))

        timed(conn, "SELECT keqa.word_to_knowledge_graph_entity(%s)", phrases[:50])  # warm the caches
        results["word_to_knowledge_graph_entity"] = summary(
            timed(conn, "SELECT keqa.word_to_knowledge_graph_entity(%s)", phrases))
        found = [conn.execute("SELECT keqa.word_to_knowledge_graph_entity(%s)", p).fetchone()[0] for p in phrases]
        # How often the phrase comes back to the entity it was made from (an ambiguous label, such as
        # "glasses" for /c/en/glasses, may link to a better connected one: /c/en/glass).
        results["word_to_knowledge_graph_entity"]["same_entity"] = sum(
            f == e for f, (e, _) in zip(found, sample))
        results["one_hop_lookup"] = summary(timed(
            conn, "SELECT keqa.categories_with_knowledge(%s, %s, 1)", one_hop))
        results["three_hop_lookup"] = summary(timed(
            conn, "SELECT keqa.categories_with_knowledge(%s, %s, 3)", three_hop))
        results["server"] = conn.execute("SHOW server_version").fetchone()[0]
    with psycopg.connect(database_url(), autocommit=True) as c:
        c.execute("DROP DATABASE keqa_bench WITH (FORCE)")

    if args.json:
        print(json.dumps(results, indent=2))
        return
    print(f"PostgreSQL {results['server']}")
    print(f"kg import: {results['kg_import_s']} s ({results['kg_edges']:,} edges, "
          f"{results['keqa_graph_edges']:,} in the K-EQA graph)")
    for key in ("word_to_knowledge_graph_entity", "one_hop_lookup", "three_hop_lookup"):
        r = results[key]
        extra = f", {r['same_entity']} back to the entity they were made from" if "same_entity" in r else ""
        print(f"{key}: median {r['median_ms']} ms, p99 {r['p99_ms']} ms over {r['n']} calls{extra}")


if __name__ == "__main__":
    main()
