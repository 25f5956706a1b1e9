"""Program synthesis: the program grammar, the shipped model, and `keqa ask` on real rooms."""

from __future__ import annotations

import json
import re
import socket
import subprocess
import sys
from contextlib import contextmanager
from pathlib import Path

import psycopg
import pytest

from conftest import KEQA, load_rooms
from keqa.dataset import programs
from keqa.dataset.render import Words
from keqa.dataset.trees import Filter, Group, Knowledge, Question
from keqa.errors import BadInput
from keqa.eval.synth import without_knowledge
from keqa.synth.actions import ProgramState, compile_programs, target_of, tokenize

ROOM = "FloorPlan27_v0"          # a test kitchen no other module of the session loads
# The hand-written robustness sets: the first written against the dataset grammar's frames, the
# second ("blind") by someone who saw only the test questions, not the frames training adds.
PARAPHRASES = [Path(__file__).parent / "data" / name for name in ("paraphrases.jsonl", "paraphrases_blind.jsonl")]


def robustness_rows(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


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


@pytest.fixture(scope="module")
def augmenter(db_url):
    from keqa.synth.augment import Augmenter

    with psycopg.connect(db_url) as conn:
        return Augmenter(dict(conn.execute("SELECT category, label FROM keqa.object_categories")))


@pytest.mark.parametrize("question, tree, heads, targets", TREES)
def test_a_training_question_said_anew_keeps_its_program(db_url, room, augmenter, question, tree, heads, targets):
    """Augmentation changes the words around a program's phrases and, in some knowledge clauses,
    the phrase (another of the review's phrases of that relation), never the program's shape: with
    its phrases kept, the new question's program gives the same answer on a real room."""
    import random

    from keqa.synth import executor
    from keqa.synth.augment import reviewed_phrases

    sql = tree_programs(tree, heads, targets)
    tokens, decoded = target_of(question, sql)
    rng = random.Random(0)
    said = [augmenter.say(tokens, decoded, rng, reshape=False) for _ in range(8)]
    assert all(s is not None for s in said)
    assert len({text for text, _ in said} | {question}) > 5          # other words each time
    reviewed = {p for ps in reviewed_phrases().values() for p in ps}
    with psycopg.connect(db_url) as conn:
        expected = executor.run_answer(conn, sql, room)
        for text, target in said:
            assert [a for a in target.actions] == decoded.actions, text   # the same program shape
            again, _ = compile_programs(target, tokenize(text))
            clauses = re.findall(r"objects_with\('\w+', '([^']*)'", again)
            if clauses == re.findall(r"objects_with\('\w+', '([^']*)'", sql):
                assert executor.run_answer(conn, again, room) == expected, text
            else:
                assert set(clauses) <= reviewed, (text, clauses)


def test_the_dataset_grammar_says_groups_as_it_always_has():
    """The forms that joining groups gained for augmentation leave the dataset's words as they were
    (a union of three, or of filters that say more than a noun, takes a comma before "or")."""
    import random

    from keqa.dataset.grammar import load_grammar
    from keqa.dataset.render import Renderer

    r = Renderer(load_grammar(), {"Apple": "apple", "Knife": "knife", "Mug": "mug"})
    union = Group((Filter("Apple"), Filter("Knife"), Filter("Mug")), "or")
    assert r.group_np(union, random.Random(0), True)[0] == "apples, knives, or mugs"
    assert r.group_np(Group((Filter("Apple"), Filter("Knife")), "or"), random.Random(0), True)[0] == "apples or knives"
    both = Group((Filter(CUT), Filter(None, "in", "Mug")), "and")
    text = r.group_np(both, random.Random(0), True)[0]
    assert re.fullmatch(r"(objects|things|items) that .+ cut food and are (in|inside) (a|the) mug", text), text


def _said(augmenter, tree: Question, draws: int, seed: int = 0) -> list[tuple[str, str, list]]:
    """(text, the program of its training target, the words it leaves unread) of a tree said by
    augmentation ``draws`` times."""
    import random

    from keqa.synth.words import unread_words

    rng = random.Random(seed)
    out = []
    for _ in range(draws):
        text, words = augmenter.renderer.question(tree, rng)
        tokens, decoded = target_of(text, programs.answer_sql(tree, words))
        out.append((text, compile_programs(decoded, tokens)[0], unread_words(tokens, decoded.spans)))
    return out


def test_augmentation_says_the_same_with_the_same_seed(augmenter):
    """Issue 15.1: the wider augmentation (reshaped trees, new frames, contractions) draws only
    from its seed: the same seed says the same questions with the same programs."""
    import random

    def said(seed):
        rng = random.Random(seed)
        out = []
        for question, tree, heads, targets in TREES + [UNION]:
            tokens, decoded = target_of(question, tree_programs(tree, heads, targets))
            out += [augmenter.say(tokens, decoded, rng) for _ in range(25)]
        return [(text, d.actions, d.spans) for text, d in out]

    assert said(5) == said(5)
    assert said(5) != said(6)


UNION = ("How many apples or knives are there?",
         Question("counting", (Group((Filter("Apple"), Filter("Knife")), "or"),)), ["apples", "knives"], [None, None])


def test_a_union_said_anew_may_gain_a_third_filter_or_one_shared_relation(augmenter):
    """Issue 15.1: "three filters joined by or" and "a mug and a plate on the counter": augmentation
    reshapes some unions (a third category; one relation for every category) and writes the program
    of the new shape, whose every phrase the question says and whose every word is read."""
    import random

    from keqa.synth.words import unread_words

    question, tree, heads, targets = UNION
    tokens, decoded = target_of(question, tree_programs(tree, heads, targets))
    rng = random.Random(0)
    shapes = set()
    for _ in range(60):
        text, target = augmenter.say(tokens, decoded, rng)
        words = tokenize(text)
        sql = compile_programs(target, words)[0]
        assert target_of(text, sql)[1].actions == target.actions, text       # the program reads back from the words
        assert unread_words(words, target.spans) == [], text
        assert "'apples'" in sql and "'knives'" in sql, (text, sql)
        relations = re.findall(r"objects_related\(keqa\.objects_named\('(\w[\w ]*)'\), '(\w+)', keqa\.objects_named\('([\w ]+)'\)\)", sql)
        if relations:   # a shared relation: every category has it, to the one target the question names once
            assert len({(r, t) for _, r, t in relations}) == 1 and len(relations) == target.actions[1:].count("named"), sql
            assert text.lower().count(relations[0][2]) == 1, text
        shapes.add((target.actions[1], bool(relations)))
    assert {("or2", False), ("or3", False), ("or2", True), ("or3", True)} <= shapes


MUGS_AND_PLATES = Question("counting", (Group((Filter("Mug", "on", "CounterTop"), Filter("Plate", "on", "CounterTop")),
                                              "or"),))


def test_a_relation_said_once_applies_to_every_filter_of_the_union(db_url, room, augmenter):
    """Issue 15.1: "mugs and plates on the counter" counts the mugs on the counter and the plates on
    it: the relation is said once, with "or" or "and", and the program relates both; on a real room
    it counts what the scene graph's relations put on the countertop."""
    from keqa.synth import executor

    said = _said(augmenter, MUGS_AND_PLATES, 40)
    expected = ("SELECT cardinality(keqa.objects_or(keqa.objects_related(keqa.objects_named('mugs'), 'on', "
                "keqa.objects_named('countertop')), keqa.objects_related(keqa.objects_named('plates'), 'on', "
                "keqa.objects_named('countertop'))))")
    assert all(sql == expected and not unread and text.count("countertop") == 1 for text, sql, unread in said), said
    assert any(re.search(r"mugs and plates", text) for text, _, _ in said)
    assert any(re.search(r"mugs,? or plates", text) for text, _, _ in said)
    with psycopg.connect(db_url) as conn:
        on_counter = conn.execute(
            """SELECT count(DISTINCT o.object_id) FROM keqa.scene_relations r
                 JOIN keqa.scene_objects o ON o.room_id = r.room_id AND o.object_id = r.subject_id
                 JOIN keqa.scene_objects t ON t.room_id = r.room_id AND t.object_id = r.object_id
                WHERE r.room_id = %s AND r.relation = 'on' AND o.category IN ('Mug', 'Plate')
                  AND t.category = 'CounterTop'""", (room,)).fetchone()[0]
        assert executor.run_answer(conn, expected, room) == on_counter


CUTTING = Knowledge("UsedFor", "/c/en/cutting_food", "cutting food", 1)


@pytest.mark.parametrize("qtype", ["existence", "counting", "enumerating"])
def test_a_used_for_clause_said_as_what_one_does_keeps_its_program(augmenter, qtype):
    """Issue 15.1: "What could I cut food with around here?", "Which things here help you cut food?":
    a UsedFor clause said as what one would do with the object is still the UsedFor look-up, and a
    gerund ("cutting food") is never put where a verb goes ("what could I cutting food with")."""
    for clause, verb in ((CUT, True), (CUTTING, False)):
        tree = Question(qtype, (Group((Filter(clause),)),))
        said = _said(augmenter, tree, 80)
        expected = programs.answer_sql(tree, Words((clause.phrase,), (None,)))
        assert all(sql == expected and not unread for _, sql, unread in said), said
        with_verb = [t for t, _, _ in said
                     if re.search(rf"(could|can) (I|you) {clause.phrase} with|I (could|can) {clause.phrase} with|"
                                  rf"to {clause.phrase} with|helps? you {clause.phrase}", t)]
        assert bool(with_verb) == verb, with_verb


def test_a_relation_after_the_frames_verb_keeps_its_program(augmenter):
    """Issue 15.1: "How many apples are there on the counter?", "What's in the fridge?": the relation
    said after the frame's verb still relates the head to its target."""
    for tree, pattern in (
            (Question("counting", (Group((Filter("Apple", "on", "CounterTop"),)),)), r"^How many apples \w+ (\w+ )*on "),
            (Question("enumerating", (Group((Filter(None, "in", "Fridge"),)),)), r"^What('s| is) (there )?in ")):
        said = _said(augmenter, tree, 120)
        words = Words(("apples" if tree.qtype == "counting" else None,), ("countertop" if tree.qtype == "counting" else "fridge",))
        assert all(sql == programs.answer_sql(tree, words) and not unread for _, sql, unread in said), said
        assert any(re.search(pattern, text) for text, _, _ in said), [t for t, _, _ in said]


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
    """The pointer copies unseen words: "tune a guitar" is in no training question and no
    phrase augmentation puts in (the review's clauses)."""
    from keqa.synth.augment import reviewed_phrases

    assert all("guitar" not in phrase for phrases in reviewed_phrases().values() for phrase in phrases)
    p = synth.one("How many things that are used to tune a guitar are there in the room?")
    assert "keqa.objects_with('UsedFor', 'tune a guitar', 1)" in p.answer_sql
    assert "categories_with('UsedFor', 'tune a guitar', 1)" in p.plan_sql


def test_beam_search_of_width_one_is_greedy_decoding_and_wider_beams_give_programs(synth):
    from keqa.synth.pointer import beam_decode
    from keqa.synth.train import batch_words

    questions = [q for q, *_ in TREES] + ["Do knives outnumber mugs here?", "Anything used to cut food near the sink?"]
    model = synth.checkpoint.model
    words, lengths = batch_words(synth.checkpoint.vocab, questions)
    greedy = model.decode(words, lengths)
    assert [(d.actions, d.spans) for d in beam_decode(model, words, lengths, width=1)] == \
        [(d.actions, d.spans) for d in greedy]
    for d in beam_decode(model, words, lengths, width=4):
        state = ProgramState()
        for action in d.actions:
            state.push(action)
        assert state.done


def test_the_model_writes_both_programs_of_known_questions(synth):
    for question, tree, heads, targets in TREES:
        p = synth.one(question)
        assert p.answer_sql == tree_programs(tree, heads, targets), question
        assert p.plan_sql == programs.plan_sql(tree, Words(tuple(heads), tuple(targets)))


@pytest.mark.parametrize("question", [
    "There are some objects used to cut food in the room. What are they?",
    "There are some things used to cut food here. What are they?",
    "There are some items that can be used to cut food in this room. Which ones?",
])
def test_the_papers_enumerating_frame_gives_an_enumeration(db_url, room, synth, question):
    """Issue 15: the paper's Enumerating frame ("There are some <F> in the room. What are they?")
    and its variants list the objects, as the Enumerating program does on a real room, not a yes/no."""
    from keqa.synth import executor

    p = synth.one(question)
    expected = "SELECT keqa.enumerate_objects(keqa.objects_with('UsedFor', 'cut food', 1))"
    assert p.answer_sql == expected, question
    with psycopg.connect(db_url) as conn:
        answer = executor.run_answer(conn, p.answer_sql, room)
    assert isinstance(answer, list) and answer, answer      # FloorPlan27_v0 has a knife: a non-empty list


def named(words: str) -> str:
    return f"keqa.objects_named('{words}')"


def related(head: str, relation: str, target: str) -> str:
    return f"keqa.objects_related({head}, '{relation}', {named(target)})"


def union(*sets: str) -> str:
    out = sets[0]
    for s in sets[1:]:
        out = f"keqa.objects_or({out}, {s})"
    return out


CUT_WITH = "keqa.objects_with('UsedFor', 'cut food', 1)"
EVERYDAY = [   # issue 15's failure classes, in words of our own (not the robustness sets')
    ("Tally up the mugs.", f"SELECT cardinality({named('mugs')})"),
    ("Any cloths hanging by the sink?", f"SELECT cardinality({related(named('cloths'), 'near', 'sink')}) > 0"),
    ("Is a knife on the countertop?", f"SELECT cardinality({related(named('knife'), 'on', 'countertop')}) > 0"),
    ("How many forks and spoons are in the drawer?",
     f"SELECT cardinality({union(related(named('forks'), 'in', 'drawer'), related(named('spoons'), 'in', 'drawer'))})"),
    ("Are there any apples or eggs or potatoes in the room?",
     f"SELECT cardinality({union(named('apples'), named('eggs'), named('potatoes'))}) > 0"),
    ("What could I cut food with around here?", f"SELECT keqa.enumerate_objects({CUT_WITH})"),
    ("Which things here help you cut food?", f"SELECT keqa.enumerate_objects({CUT_WITH})"),
    ("Is there something I could cut food with?", f"SELECT cardinality({CUT_WITH}) > 0"),
    ("How many apples are there on the countertop?", f"SELECT cardinality({related(named('apples'), 'on', 'countertop')})"),
    ("What's in the fridge?", f"SELECT keqa.enumerate_objects({related('keqa.objects_all()', 'in', 'fridge')})"),
]


@pytest.mark.parametrize("question, program", EVERYDAY, ids=[q for q, _ in EVERYDAY])
def test_everyday_frames_get_their_programs(synth, question, program):
    """Issue 15.1: colloquial frames, a relation said once for a union, "or" of three, UsedFor said
    as what one does with the object, a relation after the frame's verb: each read as meant."""
    assert synth.one(question).answer_sql == program


def test_without_knowledge_names_the_phrase_as_a_category():
    sql = "SELECT cardinality(keqa.objects_or(keqa.objects_with('UsedFor', 'cut food', 1), keqa.objects_named('mugs')))"
    assert without_knowledge(sql) == ("SELECT cardinality(keqa.objects_or(keqa.objects_named('cut food'), "
                                      "keqa.objects_named('mugs')))")


def test_a_question_that_is_no_question_is_refused(synth):
    results = synth.programs(["", "?!", "word " * 100])
    assert all(isinstance(r, BadInput) for r in results)
    assert "no words" in str(results[0]) and "too long" in str(results[2])


def test_a_word_the_program_does_not_read_is_refused_not_dropped(synth):
    """Issue 14.3: "zorblax" was dropped and the question answered as "How many objects are near
    the sink?". Every word is quoted by the program, a frame's or a function word, or the question
    is refused naming the words it could not read; a negation counts only inside a frame that has it."""
    results = synth.programs(["How many zorblax are near the sink?", "How many apples are not near the sink?",
                              "How many apples are near the sink?",
                              "Any chance there's an apple not far from the sink?"])
    assert [type(r).__name__ for r in results[1:]] == ["BadInput", "Programs", "Programs"]
    assert "the word 'not'" in str(results[1])
    # "zorblax" is refused as unread, or read as the object it names, which keqa then says it does
    # not know (test_ask_bad_input_is_a_clear_error): never dropped
    zorblax = results[0]
    assert "the word 'zorblax'" in str(zorblax) if isinstance(zorblax, BadInput) else \
        "keqa.objects_named('zorblax')" in zorblax.answer_sql



def test_a_word_said_twice_is_read_whichever_place_the_program_copies():
    """A program quotes words: the second "bottle" of "near a soap bottle that is a type of
    bottle" is read where a span copies the first (the last word of "soap bottle")."""
    from keqa.synth.words import unread_words

    tokens = tokenize("Is there an item near a soap bottle that is a type of bottle?")
    soap, bottle = tokens.index("soap"), tokens.index("bottle")
    assert unread_words(tokens, [(soap, bottle), (bottle, bottle)]) == []
    assert unread_words(tokens, [(soap, soap)]) == ["bottle"]
    assert unread_words(tokenize("How many zorblax are near the sink?"), []) == ["zorblax", "sink"]


@pytest.mark.parametrize("path", PARAPHRASES, ids=lambda p: p.stem)
def test_the_robustness_set_pairs_rephrasings_with_dataset_questions(path):
    """A hand-written robustness set (its score is measured by `keqa eval paraphrases`): at least
    100 pairs over the four types, each rephrasing different from its canonical question."""
    rows = robustness_rows(path)
    assert len(rows) >= 100 and len({r["paraphrase"] for r in rows}) == len(rows)
    assert all(set(r) == {"room", "subset", "type", "canonical", "paraphrase", "answer"} for r in rows)
    assert {r["type"] for r in rows} == {"existence", "counting", "comparing", "enumerating"}
    assert all(r["paraphrase"].lower() != r["canonical"].lower() for r in rows)


# Canonical questions of the sets' first dataset, before the curated graph, whose phrases no
# reviewed clause has ("a kind of mostly square"): the model may refuse them as unsure.
UNCURATED_CANONICALS = {
    "Is the number of items that are a kind of useful tool close to a statue or items that are part of a dresser "
    "on top of a dresser greater than the number of drawers that are above the cabinet and are close to a bowl "
    "and are a kind of mostly square and are near the desk lamp?",
    # HasProperty "usually crispy" and "round": no clause of the curated graph (kg_curated_clauses has
    # neither), so no training question says them; the retrained pointer refuses these two
    "Is the number of items that are usually crispy by an egg smaller than the number of cups close to a dining table?",
    "Is there an item that is round next to a pepper shaker here?",
}


@pytest.mark.parametrize("path", PARAPHRASES, ids=lambda p: p.stem)
def test_canonical_questions_of_the_robustness_set_get_their_programs(synth, path):
    """Every canonical question was a test question of the dataset the set was written on: the
    model reads each one, but those whose phrases the curated graph dropped, which it may refuse."""
    rows = robustness_rows(path)
    read = synth.programs([r["canonical"] for r in rows])
    assert not [r["canonical"] for r, p in zip(rows, read)
                if isinstance(p, BadInput) and r["canonical"] not in UNCURATED_CANONICALS]


EVERYDAY = Path(__file__).parent / "data" / "paraphrases_everyday.jsonl"


def test_the_everyday_set_is_what_issue_15_asks_for():
    """Everyday questions written by someone who saw no grammar, frame or other set: at least 200,
    all four types of both subsets, each with the program its writer intended and the answer the
    writer worked out by hand from the room before running it."""
    rows = robustness_rows(EVERYDAY)
    assert len(rows) >= 200 and len({r["paraphrase"] for r in rows}) == len(rows)
    assert {(r["subset"], r["type"]) for r in rows} == {
        (s, t) for s in ("keqa", "extension") for t in ("existence", "counting", "comparing", "enumerating")}
    assert all(r["program"].startswith("SELECT ") and r["answer"] == r["by_hand"] for r in rows)


@pytest.fixture(scope="module")
def everyday_rooms(db_url):
    rooms = {r["room"] for r in robustness_rows(EVERYDAY)}
    floorplans = sorted({int(r.split("_v")[0].removeprefix("FloorPlan")) for r in rooms})
    load_rooms(db_url, floorplans, 50, only=rooms)
    return rooms


def test_the_everyday_programs_give_their_answers_on_the_rooms(db_url, everyday_rooms):
    from keqa.answer import same
    from keqa.synth.executor import run_answer

    with psycopg.connect(db_url) as conn:
        for r in robustness_rows(EVERYDAY):
            got = run_answer(conn, r["program"], r["room"])
            assert same(got, r["answer"]), (r["paraphrase"], r["program"], got, r["answer"])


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
    (["How many zorblax are near the sink?", "--scene", ROOM], "'zorblax'"),   # unread, or no object called so
    (["How many apples are there?", "--scene", ROOM, "--graph", "sonar"], "unknown graph"),
    (["How many apples are there?", "--scene", ROOM, "--graph", "memory"], "--graph memory needs --run RUN"),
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


@contextmanager
def serving():
    """`keqa serve` in the session's home, answering once it says so; stopped (SIGTERM) afterwards."""
    from keqa.serve import socket_path

    server = subprocess.Popen([*KEQA, "serve"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        ready = server.stdout.readline()
        assert ready.startswith("keqa serves questions on"), (ready, server.stderr.read() if server.poll() else "")
        yield server
    finally:
        server.terminate()
        server.wait(timeout=60)
    assert server.returncode == 0 and not socket_path().exists(), server.stderr.read()


def imported(done) -> set[str]:
    """The modules a `python -X importtime` run imported."""
    return {line.rsplit("|", 1)[1].strip() for line in done.stderr.splitlines() if line.startswith("import time:")}


ASKED = [("How many apples are there?", "--json"), ("Is there a fridge in the room?", "--show-sql"),
         ("What objects used to cut food are there in the room?",)]
REFUSED = ["How many zorblax are near the sink?", "How many florbs are there?"]


def test_ask_through_keqa_serve_answers_as_alone_without_loading_the_model(room):
    """Issue 14.13: a cold `keqa ask` spent seconds importing torch and loading the model; with
    `keqa serve` running it imports neither, and says exactly what it says alone, errors included."""
    alone = [ask(q, "--scene", room, *flags) for q, *flags in ASKED]
    refused = [ask(q, "--scene", room) for q in REFUSED] + [ask("How many apples are there?", "--scene", "FloorPlan999_v0")]
    assert all(d.returncode == 0 for d in alone) and all(d.returncode == 2 for d in refused)
    with serving():
        served = [subprocess.run([sys.executable, "-X", "importtime", "-m", "keqa", "ask", q, "--scene", room, *flags],
                                 capture_output=True, text=True) for q, *flags in ASKED]
        again = [ask(q, "--scene", room) for q in REFUSED] + [ask("How many apples are there?", "--scene", "FloorPlan999_v0")]
    assert [(d.returncode, d.stdout) for d in served] == [(0, d.stdout) for d in alone]
    assert all("keqa.serve" in imported(d) and not imported(d) & {"torch", "psycopg"} for d in served)
    assert [(d.returncode, d.stdout, d.stderr) for d in again] == [(2, "", d.stderr) for d in refused]


def test_ask_works_alone_where_no_server_listens(room):
    """A socket left by a server that is gone (killed) is no server: ask answers alone."""
    from keqa.serve import socket_path

    path = socket_path()
    stale = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    stale.bind(str(path))
    stale.close()
    try:
        done = ask("How many apples are there?", "--scene", room, "--json")
        assert done.returncode == 0 and json.loads(done.stdout)["graph"] == "gt", done.stderr
        with serving():   # a new server takes the stale socket's place
            second = subprocess.run([*KEQA, "serve"], capture_output=True, text=True, timeout=120)
        assert second.returncode == 2 and second.stderr.startswith("error: a keqa server already serves"), second.stderr
    finally:
        path.unlink(missing_ok=True)


def test_the_same_seed_trains_the_same_weights(augmenter):
    """Augmentation included: the questions said anew come from the same seeded draws."""
    from keqa.synth.train import Example, train_on

    examples = [Example(f"q{i}", "keqa", "train", ROOM, tree.qtype, question, tree_programs(tree, heads, targets),
                        "", 0, "0") for i, (question, tree, heads, targets) in enumerate(TREES)]
    runs = [train_on(examples, "pointer", epochs=2, seed=3, batch_size=2, progress=False, augmenter=augmenter)
            for _ in range(2)]
    other = train_on(examples, "pointer", epochs=2, seed=4, batch_size=2, progress=False, augmenter=augmenter)
    assert runs[0].made["augmented"] > 0
    a, b, c = (r.model.state_dict() for r in (*runs, other))
    assert all(a[k].equal(b[k]) for k in a)
    assert not all(a[k].equal(c[k]) for k in a)
