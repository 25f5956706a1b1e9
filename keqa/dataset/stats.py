"""The distribution table of the dataset (PAPER.md's dataset section), from the database."""

from __future__ import annotations

from collections import defaultdict

from keqa.dataset.balance import ANSWER_CLASSES
from keqa.dataset.trees import QUESTION_TYPES


def dataset_stats(conn) -> dict:
    """{subset: {split: {questions, rooms, per_room: {min, max}, types: {type: {count, share, answers}}}}}."""
    out: dict = defaultdict(dict)
    for subset, split, questions, rooms, lo, hi in conn.execute("""
            SELECT subset, split, sum(n), count(*), min(n), max(n)
              FROM (SELECT subset, split, room_id, count(*) AS n FROM keqa.dataset_questions
                     GROUP BY 1, 2, 3) per_room
             GROUP BY 1, 2 ORDER BY 1, 2 DESC"""):
        out[subset][split] = {"questions": int(questions), "rooms": rooms, "per_room": {"min": lo, "max": hi},
                              "types": {}}
    counts = conn.execute("""
        SELECT subset, split, qtype, regexp_replace(tag, '^.*_', ''), count(*)
          FROM keqa.dataset_questions GROUP BY 1, 2, 3, 4""").fetchall()
    for subset, split, qtype, cls, n in counts:
        types = out[subset][split]["types"]
        entry = types.setdefault(qtype, {"count": 0, "answers": dict.fromkeys(ANSWER_CLASSES[qtype], 0)})
        entry["count"] += n
        entry["answers"][cls] = n
    _features(conn, out)
    for subset in out.values():
        for split in subset.values():
            split["types"] = {t: split["types"][t] for t in QUESTION_TYPES if t in split["types"]}
            for entry in split["types"].values():
                entry["share"] = round(entry["count"] / split["questions"], 4)
    return dict(out)


# The language features a split-shift check compares, read from each question's answer program
# (what the question asks for) and its tag (filters per group).
FEATURES = {
    "scene_relation": "objects_related(",
    "knowledge_clause": "objects_with(",
    "connector_or": "objects_or(",
    "connector_and": "objects_and(",
}


def _features(conn, out: dict) -> None:
    """Per subset, split and type: the share of questions with a scene relation, a knowledge clause,
    each connector, and each number of filters in a group (the most of its groups)."""
    counts: dict = defaultdict(lambda: defaultdict(int))
    totals: dict = defaultdict(int)
    for subset, split, qtype, tag, sql in conn.execute(
            "SELECT subset, split, qtype, tag, answer_sql FROM keqa.dataset_questions"):
        key = (subset, split, qtype)
        totals[key] += 1
        for name, call in FEATURES.items():
            counts[key][name] += call in sql
        sizes = [int(p) for p in tag.split("_") if p.isdigit()][: 2 if qtype == "comparing" else 1]
        counts[key][f"filters_{max(sizes)}"] += 1
    for (subset, split, qtype), n in totals.items():
        entry = out[subset][split]["types"][qtype]
        entry["features"] = {k: round(v / n, 4) for k, v in sorted(counts[(subset, split, qtype)].items())}


def split_shift(stats: dict) -> dict:
    """Per subset and type, the largest difference (points) between train and test of any feature."""
    out = {}
    for subset, splits in stats.items():
        if "train" not in splits or "test" not in splits:
            continue
        for qtype, entry in splits["train"]["types"].items():
            test = splits["test"]["types"].get(qtype, {}).get("features", {})
            train = entry.get("features", {})
            names = set(train) | set(test)
            out.setdefault(subset, {})[qtype] = round(
                max((abs(train.get(k, 0) - test.get(k, 0)) * 100 for k in names), default=0.0), 1)
    return out
