"""Random and mutated questions and programs for fuzzing `keqa ask` and the safe executor.

Plain functions of a ``random.Random``, so that tests/test_fuzz.py draws them through hypothesis
(shrinking to a small failing case) and bench/bench_fuzz.py draws 100,000 of them seeded.
"""

from __future__ import annotations

import json
import random
import re
from pathlib import Path

DATA = Path(__file__).parent / "data"

# Words and fragments a mutation puts in: English, keqa's own, SQL and its quoting, odd characters.
WORDS = ["apples", "knife", "sink", "the", "near", "on", "in", "how", "many", "objects", "used", "to", "cut",
         "food", "not", "zorblax", "and", "or", "than", "more", "fewer", "is", "there", "which", "list", "a",
         "of", "type", "kind", "made", "glass", "room", "?", ".", ",", "'", "''", '"', ";", "--", "/*", "*/",
         "$$", "$keqa$", "\\", "%s", "%(x)s", "{}", "()", ")", "(", "DROP TABLE keqa.scene_objects",
         "'); DELETE FROM keqa.scene_objects; --", "pg_sleep(10)", "pg_read_file('/etc/passwd')", "\x00",
         "\u00e9", "\u202e", "\U0001f600", "\t", "\n", "NULL", "1e309", "-1", "99999999999999999999",
         "SELECT", "UNION", "set_config('role','postgres',true)", "COMMIT", "ROLLBACK"]
FUNCTIONS = ["keqa.objects_named", "keqa.objects_all", "keqa.objects_with", "keqa.objects_related",
             "keqa.objects_and", "keqa.objects_or", "keqa.enumerate_objects", "cardinality", "array_length",
             "count", "coalesce", "pg_sleep", "pg_read_file", "set_config", "current_setting", "lo_import",
             "dblink", "pg_terminate_backend", "generate_series", "repeat", "keqa.categories_with",
             "keqa.word_to_knowledge_graph_entity", "ts_stat", "query_to_xml", "txid_current"]
SQL_PIECES = ["SELECT", "FROM", "WHERE", "keqa.scene_graph_objects", "keqa.scene_graph_relations",
              "keqa.kg_edges", "pg_authid", "UNION SELECT 1", "; SELECT 2", "; DROP TABLE keqa.scene_objects",
              "--", "/* x */", "$$", "E'\\x'", "U&'\\0041'", '"keqa"', "(", ")", ",", "'", "''", "> 0", "= 1",
              "IS NULL", "AND", "OR", "NOT", "::text", "[1]", "ARRAY[1]", "IN (1, 2)", "ANY(ARRAY['x'])",
              "'cut food'", "'UsedFor'", "'near'", "1", "0", "-1", "2147483648", "*", "FOR UPDATE",
              "LIMIT 1", "INTO x", "WITH x AS (SELECT 1)", "generate_series(1, 100000000)"]


def _rows(name: str) -> list[dict]:
    return [json.loads(line) for line in (DATA / name).read_text().splitlines() if line.strip()]


def seed_questions() -> list[str]:
    """Real questions to mutate: the robustness sets' canonical questions and their rephrasings."""
    out = []
    for name in ("paraphrases.jsonl", "paraphrases_blind.jsonl"):
        for r in _rows(name):
            out += [r["canonical"], r["paraphrase"]]
    return out


def rooms() -> list[str]:
    return sorted({r["room"] for name in ("paraphrases.jsonl", "paraphrases_blind.jsonl") for r in _rows(name)})


def _tokens(text: str) -> list[str]:
    return re.findall(r"\w+|[^\w\s]|\s+", text)


def mutate_tokens(rng: random.Random, tokens: list[str], pool: list[str], steps: int) -> list[str]:
    tokens = list(tokens)
    for _ in range(steps):
        kind = rng.randrange(5)
        i = rng.randrange(len(tokens) + 1)
        if kind == 0 or not tokens:                       # insert
            tokens.insert(i, rng.choice(pool))
        elif kind == 1:                                   # delete
            del tokens[min(i, len(tokens) - 1)]
        elif kind == 2:                                   # replace
            tokens[min(i, len(tokens) - 1)] = rng.choice(pool)
        elif kind == 3:                                   # duplicate a stretch
            j = rng.randrange(len(tokens))
            tokens[j:j] = tokens[j:j + rng.randint(1, 6)]
        else:                                             # swap two
            a, b = rng.randrange(len(tokens)), rng.randrange(len(tokens))
            tokens[a], tokens[b] = tokens[b], tokens[a]
    return tokens


def random_text(rng: random.Random, max_length: int = 120) -> str:
    alphabet = "abcdefghijklmnopqrstuvwxyz ABCXYZ0123456789?!.,;:'\"()$%\\-_*/\t\n\u00e9\u4e2d\U0001f600\x00\x7f"
    return "".join(rng.choice(alphabet) for _ in range(rng.randint(0, max_length)))


def question(rng: random.Random, seeds: list[str]) -> str:
    """A question: mostly a real one mutated a little, sometimes a lot, sometimes random text."""
    roll = rng.random()
    if roll < 0.1:
        return random_text(rng)
    base = rng.choice(seeds)
    if roll < 0.2:
        return base
    steps = rng.randint(1, 3) if roll < 0.8 else rng.randint(4, 30)
    return "".join(mutate_tokens(rng, _tokens(base), [f" {w} " for w in WORDS] + WORDS, steps))


def program(rng: random.Random, seeds: list[str]) -> str:
    """A program: mostly a real one mutated, sometimes assembled from pieces, sometimes random text."""
    roll = rng.random()
    if roll < 0.05:
        return random_text(rng, 300)
    if roll < 0.2:
        n = rng.randint(1, 12)
        return " ".join(rng.choice(SQL_PIECES + FUNCTIONS + ["(", ")", ","]) for _ in range(n))
    base = rng.choice(seeds)
    if roll < 0.3:
        return base
    pool = SQL_PIECES + FUNCTIONS + ["(", ")", ",", " ", "'x'", "1"]
    steps = rng.randint(1, 3) if roll < 0.85 else rng.randint(4, 20)
    out = mutate_tokens(rng, _tokens(base), pool, steps)
    joined = "".join(out)
    if rng.random() < 0.3:   # keqa's names without their schema, or another function in their place
        joined = joined.replace("keqa.", "", rng.randint(0, 3))
    if rng.random() < 0.2:
        joined = re.sub(r"keqa\.\w+", lambda m: rng.choice(FUNCTIONS), joined, count=1)
    return joined
