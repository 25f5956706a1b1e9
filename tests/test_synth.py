"""Program synthesis: the program grammar, the shipped model, and `keqa ask` on real rooms."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import psycopg
import pytest

from conftest import KEQA, load_rooms
from keqa.dataset import programs
from keqa.dataset.render import Words
from keqa.dataset.trees import Filter, Group, Knowledge, Question
from keqa.errors import BadInput
from keqa.eval.synth import without_knowledge
from keqa.synth.actions import ProgramState, compile_programs, target_of

ROOM = "FloorPlan27_v0"          # a test kitchen no other module of the session loads
PARAPHRASES = Path(__file__).parent / "data" / "paraphrases.jsonl"


@pytest.fixture(scope="module")
def room(db_url):
    load_rooms(db_url, [27], 1)
    return ROOM


@pytest.fixture(scope="module")
def synth():
    from keqa.synth.synthesizer import Synthesizer

    return Synthesizer.load("pointer")


def tree_programs(q: Question, heads, targets) -> str:
    return programs.answer_sql(q, Words(tuple(heads), tuple(targets)))


CUT = Knowledge("UsedFor", "/c/en/cut_food", "cut food", 1)
TREES = [
    ("How many apples are there?", Question("counting", (Group((Filter("Apple"),)),)), ["apples"], [None]),
    ("Is there a knife near the sink in the room?",
     Question("existence", (Group((Filter("Knife", "near", "Sink"),)),)), ["knife"], ["sink"]),
    ("Are there more things used to cut food than mugs on the countertop?",
     Question("comparing", (Group((Filter(CUT),)), Group((Filter("Mug", "on", "CounterTop"),))), "more"),
     ["cut food", "mugs"], [None, "countertop"]),
    ("What objects that are used to cut food and are in a drawer are there?",
     Question("enumerating", (Group((Filter(CUT), Filter(None, "in", "Drawer")), "and"),)),
     ["cut food", None], [None, "drawer"]),
]


@pytest.mark.parametrize("question, tree, heads, targets", TREES)
def test_a_program_reads_back_into_actions_and_compiles_to_itself(question, tree, heads, targets):
    sql = tree_programs(tree, heads, targets)
    tokens, decoded = target_of(question, sql)
    state = ProgramState()
    for action in decoded.actions:
        state.push(action)
    assert state.done
    answer_sql, plan_sql = compile_programs(decoded, tokens)
    assert answer_sql == sql
    assert plan_sql == programs.plan_sql(tree, Words(tuple(heads), tuple(targets)))


def test_the_grammar_refuses_what_no_program_has():
    state = ProgramState()
    for action in ("counting", "and2", "named", "<span>", "norel"):
        state.push(action)
    with pytest.raises(BadInput, match="cannot come here"):
        state.push("named")        # an intersection names one category, first
    state = ProgramState()
    state.push("existence")
    state.push("one")
    state.push("any")
    with pytest.raises(BadInput):
        state.push("norel")         # "any object" needs a relation


def test_the_model_copies_a_phrase_it_never_saw(synth):
    """The pointer copies unseen words: "store binary information" is no training phrase."""
    p = synth.one("How many things that are used to store binary information are there in the room?")
    assert "keqa.objects_with('UsedFor', 'store binary information', 1)" in p.answer_sql
    assert "categories_with('UsedFor', 'store binary information', 1)" in p.plan_sql


def test_the_model_writes_both_programs_of_known_questions(synth):
    for question, tree, heads, targets in TREES:
        p = synth.one(question)
        assert p.answer_sql == tree_programs(tree, heads, targets), question
        assert p.plan_sql == programs.plan_sql(tree, Words(tuple(heads), tuple(targets)))


def test_without_knowledge_names_the_phrase_as_a_category():
    sql = "SELECT cardinality(keqa.objects_or(keqa.objects_with('UsedFor', 'cut food', 1), keqa.objects_named('mugs')))"
    assert without_knowledge(sql) == ("SELECT cardinality(keqa.objects_or(keqa.objects_named('cut food'), "
                                      "keqa.objects_named('mugs')))")


def test_a_question_that_is_no_question_is_refused(synth):
    results = synth.programs(["", "?!", "word " * 100])
    assert all(isinstance(r, BadInput) for r in results)
    assert "no words" in str(results[0]) and "too long" in str(results[2])


def test_the_robustness_set_pairs_rephrasings_with_dataset_questions():
    """The hand-written robustness set (its score is measured by `keqa eval paraphrases`): at least
    100 pairs over the four types, each rephrasing different from its canonical question."""
    rows = [json.loads(line) for line in PARAPHRASES.read_text().splitlines() if line.strip()]
    assert len(rows) >= 100
    assert all(set(r) == {"room", "subset", "type", "canonical", "paraphrase", "answer"} for r in rows)
    assert {r["type"] for r in rows} == {"existence", "counting", "comparing", "enumerating"}
    assert all(r["paraphrase"].lower() != r["canonical"].lower() for r in rows)


def test_canonical_questions_of_the_robustness_set_get_their_programs(synth):
    """Every canonical question is a test question of the dataset: the model reads each one."""
    rows = [json.loads(line) for line in PARAPHRASES.read_text().splitlines() if line.strip()]
    read = synth.programs([r["canonical"] for r in rows])
    assert not [r["canonical"] for r, p in zip(rows, read) if isinstance(p, BadInput)]


# -- keqa ask on a real room ------------------------------------------------------------------

def count(db_url, room, category) -> int:
    with psycopg.connect(db_url) as conn:
        return conn.execute("SELECT count(*) FROM keqa.scene_objects WHERE room_id = %s AND category = %s",
                            (room, category)).fetchone()[0]


def ask(*args):
    return subprocess.run([*KEQA, "ask", *args], capture_output=True, text=True)


def test_ask_answers_from_the_rooms_scene_graph(db_url, room):
    done = ask("How many apples are there?", "--scene", room, "--json")
    assert done.returncode == 0, done.stderr
    out = json.loads(done.stdout)
    assert set(out) == {"question", "scene", "answer", "answer_sql", "plan_sql", "graph"}
    assert out["answer"] == count(db_url, room, "Apple") and out["graph"] == "gt"
    assert out["answer_sql"] == "SELECT cardinality(keqa.objects_named('apples'))"
    done = ask("Is there a fridge in the room?", "--scene", room, "--show-sql")
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines()[0] == ("yes" if count(db_url, room, "Fridge") else "no")
    assert "answer SQL: SELECT cardinality(keqa.objects_named('fridge')) > 0" in done.stdout
    assert "plan SQL: SELECT * FROM keqa.scene_priori_relations_joint" in done.stdout


def test_ask_lists_what_the_room_has(db_url, room):
    with psycopg.connect(db_url) as conn:
        conn.execute("SELECT set_config('keqa.room', %s, false)", (room,))
        expected = conn.execute("SELECT keqa.enumerate_objects(keqa.objects_with('UsedFor', 'cut food', 1))").fetchone()[0]
    done = ask("What objects used to cut food are there in the room?", "--scene", room, "--json")
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["answer"] == expected


@pytest.mark.parametrize("args, message", [
    (["How many apples are there?", "--scene", "FloorPlan999_v0"], "unknown room FloorPlan999_v0"),
    (["How many florbs are there?", "--scene", ROOM], "knows no object called 'florbs'"),
    (["", "--scene", ROOM], "no words"),
    (["How many apples are there?", "--scene", ROOM, "--graph", "memory"], "unknown graph"),
])
def test_ask_bad_input_is_a_clear_error(room, args, message):
    done = ask(*args)
    assert done.returncode == 2, (done.stdout, done.stderr)
    assert message in done.stderr and "Traceback" not in done.stderr


def test_a_question_carrying_sql_runs_nothing(db_url, room):
    with psycopg.connect(db_url) as conn:
        before = conn.execute("SELECT count(*) FROM keqa.scene_objects").fetchone()[0]
    done = ask("How many a knife'); DROP TABLE keqa.scene_objects; -- are there?", "--scene", room)
    assert done.returncode == 2 and "Traceback" not in done.stderr, done.stderr
    with psycopg.connect(db_url) as conn:
        assert conn.execute("SELECT count(*) FROM keqa.scene_objects").fetchone()[0] == before


def test_the_same_seed_trains_the_same_weights():
    from keqa.synth.train import Example, train_on

    examples = [Example(f"q{i}", "keqa", "train", ROOM, tree.qtype, question, tree_programs(tree, heads, targets),
                        "", 0, "0") for i, (question, tree, heads, targets) in enumerate(TREES)]
    runs = [train_on(examples, "pointer", epochs=2, seed=3, batch_size=2, progress=False) for _ in range(2)]
    other = train_on(examples, "pointer", epochs=2, seed=4, batch_size=2, progress=False)
    a, b, c = (r.model.state_dict() for r in (*runs, other))
    assert all(a[k].equal(b[k]) for k in a)
    assert not all(a[k].equal(c[k]) for k in a)
