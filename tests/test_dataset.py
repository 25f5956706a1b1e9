"""The K-EQA dataset generator, on real rooms: balanced, reproducible, every answer proven."""

from __future__ import annotations

import json
import re
import subprocess

import psycopg
import pytest

from conftest import KEQA, load_rooms
from keqa.dataset import generate as gen
from keqa.dataset.balance import ANSWER_CLASSES
from keqa.dataset.stats import dataset_stats
from keqa.errors import BadInput, KeqaError

# A kitchen, a living room, a bedroom and a bathroom FloorPlan of each split, 10 variants each.
FLOORPLANS = [1, 2, 26, 201, 226, 301, 326, 401, 426]
VARIANTS = 10


@pytest.fixture(scope="module")
def rooms(db_url):
    load_rooms(db_url, FLOORPLANS, VARIANTS)
    with psycopg.connect(db_url) as conn:
        ids = [r for (r,) in conn.execute(
            "SELECT room_id FROM keqa.scene_rooms r JOIN keqa.scene_layouts l USING (layout_id) "
            "WHERE l.floorplan = ANY(%s) AND r.variant < %s ORDER BY l.floorplan, r.variant", (FLOORPLANS, VARIANTS))]
    assert len(ids) == len(FLOORPLANS) * VARIANTS
    return ids


@pytest.fixture(scope="module")
def keqa_jsonl(rooms, tmp_path_factory):
    out = tmp_path_factory.mktemp("dataset") / "keqa.jsonl"
    report = gen.generate("keqa", rooms, workers=2, seed=7, out=out, progress=False)
    assert report.questions == report.sql_checked > 0
    return out


def lines(path):
    return [json.loads(line) for line in path.read_text().splitlines()]


def test_jsonl_has_every_field(keqa_jsonl):
    rows = lines(keqa_jsonl)
    assert set(rows[0]) == {"id", "subset", "split", "room", "type", "tag", "subtag", "question", "answer_sql",
                            "plan_sql", "answer", "answer_text"}
    assert {r["subset"] for r in rows} == {"keqa"}
    assert {r["type"] for r in rows} == set(ANSWER_CLASSES)
    assert len({r["id"] for r in rows}) == len(rows)


def test_answers_are_balanced_per_type(db_url, keqa_jsonl, rooms):
    with psycopg.connect(db_url) as conn:
        stats = dataset_stats(conn)["keqa"]
    for split, s in stats.items():
        assert s["per_room"]["max"] == 10
        for qtype, entry in s["types"].items():
            counts = set(entry["answers"].values())
            assert len(counts) == 1, (split, qtype, entry)  # uniform over the type's answers
        sizes = [e["count"] for e in s["types"].values()]
        assert max(sizes) - min(sizes) <= 3, sizes        # 25% per type, up to rounding over few rooms


def test_every_subtag_has_a_uniform_answer_distribution(keqa_jsonl):
    groups: dict = {}
    for r in lines(keqa_jsonl):
        assert r["subtag"].startswith(r["tag"] + "_")
        signature = (r["split"], r["type"], r["tag"].rsplit("_", 1)[0], r["subtag"][len(r["tag"]):])
        groups.setdefault(signature, []).append(r["tag"].rsplit("_", 1)[1])
    for signature, answers in groups.items():
        counts = {a: answers.count(a) for a in set(answers)}
        assert set(counts) == set(ANSWER_CLASSES[signature[1]]) and len(set(counts.values())) == 1, (signature, counts)


def test_stored_answers_equal_their_programs_run_afresh(db_url, keqa_jsonl):
    rows = lines(keqa_jsonl)
    with psycopg.connect(db_url) as conn:
        stored = {qid: answer for qid, answer in conn.execute(
            "SELECT question_id, answer FROM keqa.dataset_questions WHERE subset = 'keqa'")}
        for r in rows:
            conn.execute("SELECT set_config('keqa.room', %s, false)", (r["room"],))
            assert conn.execute(r["answer_sql"]).fetchone()[0] == r["answer"] == stored[r["id"]], r
            plan = conn.execute(r["plan_sql"]).fetchall()  # runs, returning prior triplets
            assert all(len(row) == 7 for row in plan)


def test_programs_quote_the_question(keqa_jsonl):
    relations = {"in", "on", "above", "below", "near"}
    for r in lines(keqa_jsonl):
        text = r["question"].lower()
        for phrase in re.findall(r"'([^']*)'", r["answer_sql"] + " " + r["plan_sql"]):
            if phrase not in relations and not re.fullmatch(r"[A-Z][A-Za-z]+", phrase):
                assert phrase.lower() in text, (phrase, r["question"])


def relation_targets(conn, row) -> list[int]:
    """How many objects of each relation target of a question the room holds."""
    conn.execute("SELECT set_config('keqa.room', %s, false)", (row["room"],))
    return [conn.execute("SELECT cardinality(keqa.objects_named(%s))", (target,)).fetchone()[0]
            for target in re.findall(r"'(?:in|on|above|below|near)', keqa\.objects_named\('([^']*)'\)", row["answer_sql"])]


def test_a_relation_to_an_object_the_room_lacks_is_only_counted(db_url, keqa_jsonl):
    with psycopg.connect(db_url) as conn:
        lacking = {r["type"] for r in lines(keqa_jsonl) if 0 in relation_targets(conn, r)}
    assert lacking == {"counting"}


def test_the_articles_tell_nothing_of_the_answer(db_url, keqa_jsonl):
    """"the X" of the room's one X, "a X" otherwise: per type and articles, answers are uniform."""
    groups: dict = {}
    with psycopg.connect(db_url) as conn:
        for r in lines(keqa_jsonl):
            articles = tuple("the" if n == 1 else "a" for n in relation_targets(conn, r))
            answers = groups.setdefault((r["split"], r["type"], articles), {})
            answers[r["tag"].rsplit("_", 1)[1]] = answers.get(r["tag"].rsplit("_", 1)[1], 0) + 1
    for key, answers in groups.items():
        assert set(answers) == set(ANSWER_CLASSES[key[1]]) and len(set(answers.values())) == 1, (key, answers)


@pytest.mark.parametrize("relation, phrase, reads_well", [
    ("IsA", "herb", True), ("IsA", "musical instrument", True),
    ("IsA", "useful", False), ("IsA", "frequently", False), ("IsA", "db context", False),  # cn100k's noise
    ("HasA", "handle", True), ("HasA", "write knowledge", False),
    ("HasProperty", "sharp", True), ("HasProperty", "broken", True), ("HasProperty", "interest", False),
    ("ReceivesAction", "eaten", True), ("ReceivesAction", "eat", False),
    ("UsedFor", "cut food", True), ("UsedFor", "help you", False),
])
def test_knowledge_clauses_read_as_english(relation, phrase, reads_well):
    from keqa.kg.curate import reads_well as proposed

    assert proposed(relation, phrase) is reads_well


def test_acronyms_take_a_plain_plural():
    from keqa.dataset.grammar import load_grammar
    from keqa.dataset.render import Renderer

    renderer = Renderer(load_grammar(), {"CD": "cd", "Television": "television"})
    assert renderer.plural("CD") == "CDs" and renderer.plural("TV stand") == "TV stands"
    assert renderer.plural("television") == "televisions"


def test_same_seed_same_bytes_with_any_number_of_workers(rooms, keqa_jsonl, tmp_path):
    again = tmp_path / "again.jsonl"
    gen.generate("keqa", rooms, workers=1, seed=7, out=again, progress=False)
    assert again.read_bytes() == keqa_jsonl.read_bytes()
    other = tmp_path / "other.jsonl"
    gen.generate("keqa", rooms, workers=1, seed=8, out=other, progress=False)
    assert other.read_bytes() != keqa_jsonl.read_bytes()
    gen.generate("keqa", rooms, workers=2, seed=7, out=again, progress=False)  # leave seed 7 in the database


def test_extension_groups_have_two_or_three_filters(db_url, rooms, tmp_path):
    # The Extension's groups over the curated graph's few clauses need more rooms to balance than
    # the K-EQA subset: twice the variants of the same FloorPlans.
    load_rooms(db_url, FLOORPLANS, 2 * VARIANTS)
    more = [f"FloorPlan{fp}_v{v}" for fp in FLOORPLANS for v in range(2 * VARIANTS)]
    out = tmp_path / "extension.jsonl"
    gen.generate("extension", more, workers=2, seed=7, out=out, progress=False)
    rows = lines(out)
    sizes = set()
    for r in rows:
        parts = r["tag"].split("_")
        sizes.update(parts[2:4] if parts[0] == "COMPARE" else parts[1:2])
    assert sizes == {"2", "3"}
    assert any(" or " in r["question"] for r in rows) and any(" that " in r["question"] for r in rows)
    assert any("objects_and" in r["answer_sql"] for r in rows) and any("objects_or" in r["answer_sql"] for r in rows)


def test_a_program_that_disagrees_with_the_evaluator_stops_generation(db_url, rooms, monkeypatch):
    """Break the evaluator's knowledge when the chosen questions are checked (the candidates and
    the balance stay honest) and the generator must refuse, not store a wrong answer."""
    honest_questions = gen._questions

    def lying(batch):
        ctx = gen._context
        honest = ctx.knowledge
        ctx.knowledge = {clause: frozenset() for clause in honest}  # no object has any knowledge
        try:
            return honest_questions(batch)
        finally:
            ctx.knowledge = honest

    monkeypatch.setattr(gen, "_questions", lying)
    with psycopg.connect(db_url) as conn:
        before = conn.execute("SELECT count(*), md5(string_agg(question, '' ORDER BY question_id)) "
                              "FROM keqa.dataset_questions").fetchone()
    with pytest.raises(KeqaError, match="its answer program says"):
        gen.generate("keqa", rooms, workers=1, seed=7, progress=False)
    with psycopg.connect(db_url) as conn:
        assert conn.execute("SELECT count(*), md5(string_agg(question, '' ORDER BY question_id)) "
                            "FROM keqa.dataset_questions").fetchone() == before


def test_unknown_room_or_subset_is_a_clear_error(rooms):
    with pytest.raises(BadInput, match="unknown subset"):
        gen.generate("squad", rooms[:2], progress=False)
    with pytest.raises(BadInput, match="unknown room id FloorPlan999_v0"):
        gen.generate("keqa", ["FloorPlan999_v0"], progress=False)
    done = subprocess.run([*KEQA, "dataset", "generate", "--subset", "keqa", "--rooms", "FloorPlan1_v77"],
                          capture_output=True, text=True)
    assert done.returncode == 2 and "unknown room id" in done.stderr and "Traceback" not in done.stderr
    done = subprocess.run([*KEQA, "dataset", "generate", "--subset", "nope"], capture_output=True, text=True)
    assert done.returncode == 2 and "unknown subset" in done.stderr


def test_stats_command(keqa_jsonl):
    done = subprocess.run([*KEQA, "dataset", "stats", "--json"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    stats = json.loads(done.stdout)
    assert sum(s["questions"] for s in stats["keqa"].values()) == len(lines(keqa_jsonl))


@pytest.mark.parametrize("out", ["/etc/hostname/x.jsonl", "DIR"])
def test_an_unwritable_output_is_refused_before_any_work(db_url, rooms, tmp_path, out):
    """Issue 14.7: `--out /unwritable/x.jsonl` committed the questions, then failed writing the file.
    The output is checked first: nothing is generated or replaced."""
    out = str(tmp_path) if out == "DIR" else out
    query = "SELECT count(*), md5(string_agg(question_id || question, '' ORDER BY question_id)) FROM keqa.dataset_questions"
    with psycopg.connect(db_url) as conn:
        before = conn.execute(query).fetchone()
    done = subprocess.run([*KEQA, "dataset", "generate", "--subset", "extension", "--rooms", rooms[0], "--rooms",
                           rooms[-1], "--out", out, "--quiet"], capture_output=True, text=True)
    assert done.returncode == 2, (done.stdout, done.stderr)
    assert f"cannot write {out}" in done.stderr and "Traceback" not in done.stderr
    assert "questions for" not in done.stdout
    with psycopg.connect(db_url) as conn:
        assert conn.execute(query).fetchone() == before
