"""Draw the hand-judged sample of test questions and write what a judge needs, no stored answers.

    python bench/judged_sample.py [--out questions.jsonl] [--seed 2026] [--per 16]

Per subset and question type, ``--per`` test questions drawn by the seed (2 x 4 x 16 = 128), each
with the room's objects (``Category#n``) and the scene-relation facts about the objects it relates
things to. A judge who did not write the curated knowledge graph answers them from this file and
the brief (tests/data/judged_brief.md); tests/data/judged.jsonl keeps the questions, the stored and
the judge's answers (tests/test_judged.py checks them).
"""

from __future__ import annotations

import argparse
import json
import random
import re
from collections import Counter

from keqa.db import connect

RELATION_TARGET = re.compile(r"'(in|on|above|below|near)', keqa\.objects_named\('((?:[^']|'')*)'\)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="questions.jsonl")
    parser.add_argument("--seed", type=int, default=2026)
    parser.add_argument("--per", type=int, default=16)
    args = parser.parse_args()
    out = []
    with connect() as conn:
        chosen = []
        for subset in ("keqa", "extension"):
            for qtype in ("existence", "counting", "comparing", "enumerating"):
                ids = [r[0] for r in conn.execute("""
                    SELECT question_id FROM keqa.dataset_questions
                     WHERE subset = %s AND split = 'test' AND qtype = %s ORDER BY question_id""", (subset, qtype))]
                chosen += random.Random(f"{args.seed}/{subset}/{qtype}").sample(ids, args.per)
        for qid in chosen:
            room, question, sql, qtype, subset = conn.execute("""
                SELECT room_id, question, answer_sql, qtype, subset FROM keqa.dataset_questions
                 WHERE question_id = %s""", (qid,)).fetchone()
            objects = conn.execute("""
                SELECT o.object_id, o.category FROM keqa.scene_objects o JOIN keqa.object_categories c USING (category)
                 WHERE o.room_id = %s AND NOT c.structural ORDER BY o.category, o.object_id""", (room,)).fetchall()
            name, n = {}, Counter()
            for oid, category in objects:
                n[category] += 1
                name[oid] = f"{category}#{n[category]}"
            facts = []
            for relation, words in sorted(set(RELATION_TARGET.findall(sql))):
                category = conn.execute("SELECT keqa.word_to_scene_object_category(%s)",
                                        (words.replace("''", "'"),)).fetchone()[0]
                for s, o in conn.execute("""
                        SELECT r.subject_id, r.object_id FROM keqa.scene_relations r
                          JOIN keqa.scene_objects t ON t.room_id = r.room_id AND t.object_id = r.object_id
                         WHERE r.room_id = %s AND r.relation = %s AND t.category = %s""", (room, relation, category)):
                    if s in name and o in name:
                        facts.append(f"{name[s]} is {relation} {name[o]}")
            out.append({"id": qid, "subset": subset, "type": qtype, "question": question,
                        "objects": [name[o] for o, _ in objects], "relation_facts": sorted(set(facts))})
    random.Random(args.seed).shuffle(out)
    with open(args.out, "w", encoding="utf-8") as f:
        for q in out:
            f.write(json.dumps(q) + "\n")
    print(f"{len(out)} questions -> {args.out}")


if __name__ == "__main__":
    main()
