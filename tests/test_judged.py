"""The hand-judged sample: test questions answered by a person-like judge before seeing the stored
answer (tests/data/judged.jsonl, drawn at random by a seed from both subsets and all types, judged
by someone who did not write the curated knowledge graph). The stored answers must agree with the
judge on at least 95% of them, and the programs must still give the stored answers on the rooms."""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

import psycopg
import pytest

from conftest import load_rooms

JUDGED = Path(__file__).parent / "data" / "judged.jsonl"
ROWS = [json.loads(line) for line in JUDGED.read_text().splitlines()]


def same(a, b) -> bool:
    """Answers compared as a person would: a list of (category, count) in any order."""
    if isinstance(a, list) and isinstance(b, list):
        return sorted((x["category"], x["count"]) for x in a) == sorted((x["category"], x["count"]) for x in b)
    return a == b


def test_the_sample_is_what_the_issue_asks_for():
    assert len(ROWS) >= 100
    assert {(r["subset"], r["type"]) for r in ROWS} == {
        (s, t) for s in ("keqa", "extension") for t in ("existence", "counting", "comparing", "enumerating")}
    assert all(r["split"] == "test" for r in ROWS)
    assert len({r["id"] for r in ROWS}) == len(ROWS)


def test_the_judge_agrees_with_the_stored_answers():
    agree = [same(r["judge_answer"], r["answer"]) for r in ROWS]
    assert [r["agree"] for r in ROWS] == agree          # the file's own verdicts are right
    by_type = Counter(r["type"] for r, ok in zip(ROWS, agree) if ok)
    assert sum(agree) / len(ROWS) >= 0.95, (sum(agree), len(ROWS), by_type)


@pytest.fixture(scope="module")
def judged_rooms(db_url):
    rooms = {r["room"] for r in ROWS}
    floorplans = sorted({int(r.split("_v")[0].removeprefix("FloorPlan")) for r in rooms})
    load_rooms(db_url, floorplans, 50, only=rooms)
    return rooms


def test_the_programs_still_give_the_stored_answers(db_url, judged_rooms):
    from keqa.synth.executor import run_answer

    with psycopg.connect(db_url) as conn:
        for r in ROWS:
            got = run_answer(conn, r["answer_sql"], r["room"])
            assert same(got, r["answer"]), (r["id"], r["question"], got, r["answer"])
