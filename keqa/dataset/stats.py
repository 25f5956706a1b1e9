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
    for subset in out.values():
        for split in subset.values():
            split["types"] = {t: split["types"][t] for t in QUESTION_TYPES if t in split["types"]}
            for entry in split["types"].values():
                entry["share"] = round(entry["count"] / split["questions"], 4)
    return dict(out)
