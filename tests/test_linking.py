"""Linking that forgives form and finds meaning (issue 15.2), and the did-you-mean of a question keqa
cannot read (15.3): real look-ups on the imported ConceptNet graph, a real room, the real encoder."""

from __future__ import annotations

import json
import subprocess

import psycopg
import pytest

from conftest import KEQA, load_rooms
from keqa.kg import lemmas, linking, meaning
from keqa.synth import executor

ROOM = "FloorPlan204_v0"     # a living room with a coffee table, a desk and a dining table
TABLES = {"CoffeeTable", "CounterTop", "Desk", "DiningTable", "SideTable"}


@pytest.fixture(scope="module")
def room(db_url):
    load_rooms(db_url, [204], 1)
    return ROOM


def entity(conn, phrase, relation=None):
    return conn.execute("SELECT entity, how FROM keqa.phrase_link(%s, %s)", (phrase, relation)).fetchone()


def categories(conn, phrase):
    return conn.execute("SELECT array_agg(category ORDER BY category), min(how) FROM keqa.phrase_categories(%s)",
                        (phrase,)).fetchone()


# -- form -------------------------------------------------------------------------------------------

def test_a_knowledge_phrase_links_whatever_its_inflection(conn):
    key = lambda p: conn.execute("SELECT keqa.lemma_key(%s)", (p,)).fetchone()[0]  # noqa: E731
    forms = ("for brushing teeth", "to brush teeth", "brushed teeth", "brushing your teeth", "brushes his teeth")
    linked = {entity(conn, said) for said in forms}
    assert len(linked) == 1 and next(iter(linked))[1] == "lemma", linked
    # ConceptNet says it twice (brush_teeth, brush_your_tooth): one key, and every form finds the best connected
    label = conn.execute("SELECT label FROM keqa.kg_entities WHERE entity = %s", (next(iter(linked))[0],)).fetchone()[0]
    assert key(label) == key("brush teeth") == "brush tooth"
    assert key("dry your hair") == key("drying hair") == key("dry hair")
    # a reviewed clause: every form of its phrase selects its types
    for said in ("keeping food cold", "to keep food cold", "for keeping the food cold", "keeps food cold"):
        assert conn.execute("SELECT array(SELECT keqa.curated_categories('UsedFor', %s))", (said,)).fetchone()[0] \
            == ["Fridge"], said


def test_lemmas_as_well_as_stems(conn):
    # english_stem alone keeps "kept" and "keep" apart; the lemma joins them
    assert conn.execute("SELECT (ts_lexize('english_stem', 'kept'))[1] <> (ts_lexize('english_stem', 'keep'))[1]"
                        ).fetchone()[0]
    key = lambda p: conn.execute("SELECT keqa.lemma_key(%s)", (p,)).fetchone()[0]  # noqa: E731
    assert key("kept food cold") == key("keeping the food cold") == key("keep food cold") == "keep food cold"
    assert key("for baking") == key("bake")
    assert conn.execute("SELECT array(SELECT keqa.curated_categories('UsedFor', 'kept the food cold'))"
                        ).fetchone()[0] == ["Fridge"]


def test_irregular_forms_are_what_the_rule_gives(conn):
    shipped = conn.execute("SELECT keqa.irregular_forms()").fetchone()[0]
    assert shipped == lemmas.irregular_forms(conn)
    assert shipped["took"] == "take" and shipped["teeth"] == "tooth" and "left" not in shipped


# -- generic nouns ----------------------------------------------------------------------------------

def test_a_generic_noun_names_the_categories_under_it(conn):
    assert categories(conn, "the tables") == (sorted(TABLES), "generic")
    lights, how = categories(conn, "a light")
    assert how == "generic" and {"DeskLamp", "FloorLamp"} <= set(lights)
    assert categories(conn, "counter") == (["CounterTop"], "name")        # a category's own name: that one
    assert categories(conn, "seats")[1] == "reviewed"                      # the review's IsA clause
    assert conn.execute("SELECT keqa.categories_named('table')").fetchone()[0] == sorted(TABLES)


def test_on_the_table_covers_every_table_category_in_a_real_room(conn, room):
    present = {c for (c,) in conn.execute("SELECT DISTINCT category FROM keqa.scene_objects WHERE room_id = %s "
                                          "AND category = ANY(%s)", (room, list(TABLES)))}
    assert len(present) >= 3, present
    union = "keqa.objects_named('" + sorted(present)[0] + "')"
    for c in sorted(present)[1:]:
        union = f"keqa.objects_or({union}, keqa.objects_named('{c}'))"
    by_category = executor.run_answer(
        conn, f"SELECT cardinality(keqa.objects_related(keqa.objects_all(), 'on', {union}))", room)
    on_the_table = executor.run_answer(
        conn, "SELECT cardinality(keqa.objects_related(keqa.objects_all(), 'on', keqa.objects_named('the table')))",
        room)
    assert on_the_table == by_category > 0
    tables = executor.run_answer(conn, "SELECT cardinality(keqa.objects_named('tables'))", room)
    assert tables == conn.execute("SELECT count(*) FROM keqa.scene_objects WHERE room_id = %s AND category = ANY(%s)",
                                  (room, list(TABLES))).fetchone()[0]


# -- meaning ----------------------------------------------------------------------------------------

@pytest.fixture
def needs_vector(conn):
    """Skip where the test session's server has no pgvector (asked of that server, once it is up)."""
    if not meaning.available(conn):
        pytest.skip("the server has no pgvector")


def test_a_phrase_no_words_match_links_by_meaning(conn, needs_vector):
    found = linking.link(conn, "chopping veggies", "UsedFor")
    assert found["entity"]["how"] == "meaning" and found["entity"]["entity"] == "/c/en/chopping_vegetables"
    assert found["entity"]["similarity"] >= found["meaning_floor"]
    assert found["clause"]["categories"] == ["Knife"]


def test_a_phrase_with_nothing_close_enough_links_to_nothing(conn, needs_vector):
    for phrase in ("zorblax quux", "launching a rocket into orbit"):
        found = linking.link(conn, phrase, "UsedFor")
        assert found["entity"] is None and found["categories"]["categories"] == [], phrase
        assert found["clause"]["categories"] == []
        norm, vector = meaning.embed_asked(conn, phrase)
        nearest = conn.execute(
            """SELECT max(1 - (e.embedding OPERATOR(public.<=>) %s::public.vector))
                 FROM keqa.meaning_targets() t JOIN keqa.phrase_embeddings e ON e.phrase_norm = t.phrase_norm""",
            (vector,)).fetchone()[0]
        assert nearest is not None and nearest < found["meaning_floor"]   # it was tried, and fell short


def test_the_phrases_a_program_quotes_are_kept_up_to_a_bound(conn, needs_vector, monkeypatch):
    """What prepare() learnt of a quoted phrase is kept for the next program, the oldest forgotten past
    ASKED_KEPT (a resident keqa serve hears phrases without end), and a forgotten one is learnt again."""
    monkeypatch.setattr(meaning, "_asked", {})
    monkeypatch.setattr(meaning, "ASKED_KEPT", 2)
    program = "SELECT keqa.objects_with('UsedFor', '{}')"
    first = meaning.prepare(conn, program.format("chopping veggies"))
    assert list(first) == [conn.execute("SELECT keqa.normalize_phrase('chopping veggies')").fetchone()[0]]
    for phrase in ("cutting bread", "drying the body", "storing food"):
        meaning.prepare(conn, program.format(phrase))
        assert len(meaning._asked) <= 2
    assert all(q[2] != "chopping veggies" for q in meaning._asked)
    assert meaning.prepare(conn, program.format("chopping veggies")) == first


def test_linking_by_meaning_is_deterministic(conn, needs_vector):
    phrase = "chopping veggies"
    norm = conn.execute("SELECT keqa.normalize_phrase(%s)", (phrase,)).fetchone()[0]
    first = linking.link(conn, phrase, "UsedFor")
    assert first["entity"]["how"] == "meaning"
    meaning.encode(["something else entirely", "and more"])     # other phrases between, in a batch
    meaning._encode_alone.cache_clear()
    assert linking.link(conn, phrase, "UsedFor") == first
    # what a question says is never written: its embedding lives in the look-up's transaction alone
    assert not conn.execute("SELECT EXISTS (SELECT FROM keqa.phrase_embeddings WHERE phrase_norm = %s)",
                            (norm,)).fetchone()[0]
    runs = [subprocess.run([*KEQA, "kg", "link", phrase, "-r", "UsedFor", "--json"], capture_output=True, text=True)
            for _ in range(2)]
    assert runs[0].returncode == 0, runs[0].stderr
    assert json.loads(runs[0].stdout) == json.loads(runs[1].stdout) == first


def test_kg_link_shows_how_a_phrase_linked():
    run = subprocess.run([*KEQA, "kg", "link", "tables", "--json"], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    found = json.loads(run.stdout)
    assert found["entity"]["entity"] == "/c/en/table" and found["entity"]["how"] == "lemma"
    assert found["categories"] == {"how": "generic", "categories": sorted(TABLES)}
    text = subprocess.run([*KEQA, "kg", "link", "for brushing teeth"], capture_output=True, text=True)
    assert text.returncode == 0 and "(lemma: 'brush your tooth')" in text.stdout
    bad = subprocess.run([*KEQA, "kg", "link", "cut food", "-r", "Nonsense"], capture_output=True, text=True)
    assert bad.returncode == 2 and "unknown relation 'Nonsense'" in bad.stderr and "Traceback" not in bad.stderr


# -- did you mean -----------------------------------------------------------------------------------

def test_a_question_keqa_cannot_read_names_the_words_and_offers_a_reading(room):
    run = subprocess.run([*KEQA, "ask", "How many knifes are on the dining table?", "--scene", room],
                         capture_output=True, text=True)
    assert run.returncode == 2 and "Traceback" not in run.stderr
    lines = run.stderr.strip().splitlines()
    assert lines[0] == ("error: keqa could not read the word 'knifes' of the question; "
                        "did you mean: How many knives are on the dining table?"), lines
    assert len(lines) == 2 and lines[1].startswith("  hint: ")
    suggested = subprocess.run([*KEQA, "ask", "How many knives are on the dining table?", "--scene", room],
                               capture_output=True, text=True)
    assert suggested.returncode == 0, suggested.stderr      # the reading offered is one keqa reads


def test_no_reading_is_offered_where_none_reads(room):
    # ("How many florbs ...?" now reads as "How many floors ...?", which the shipped model reads)
    run = subprocess.run([*KEQA, "ask", "How many apples are on the dining table in florbs?", "--scene", room],
                         capture_output=True, text=True)
    assert run.returncode == 2 and "Traceback" not in run.stderr
    assert run.stderr.startswith("error: keqa could not read the word 'florbs' of the question\n")


# -- linking once (issue 14.11) ---------------------------------------------------------------------
def test_every_kept_link_is_what_linking_anew_gives(conn):
    """keqa.link_phrases keeps, for the graph's phrases, exactly what phrase_categories and
    curated_categories give them: every row of a fill, checked."""
    filled = conn.execute("SELECT keqa.link_phrases()").fetchone()[0]
    assert filled == conn.execute("SELECT (SELECT count(*) FROM keqa.linked_names) + "
                                  "(SELECT count(*) FROM keqa.linked_clauses)").fetchone()[0] > 2000
    names = conn.execute("""SELECT l.phrase_norm FROM keqa.linked_names l
                             WHERE l.categories IS DISTINCT FROM
                                   ARRAY(SELECT c.category FROM keqa.phrase_categories(l.phrase_norm) c ORDER BY 1)""").fetchall()
    clauses = conn.execute("""SELECT l.relation, l.phrase_norm FROM keqa.linked_clauses l
                               WHERE l.categories IS DISTINCT FROM
                                     ARRAY(SELECT keqa.curated_categories(l.relation, l.phrase_norm))""").fetchall()
    assert names == [] and clauses == []
    kept = dict(conn.execute("SELECT phrase_norm, categories FROM keqa.linked_names "
                             "WHERE phrase_norm IN ('tables', 'knives', 'furniture')"))
    assert kept["tables"] == sorted(TABLES) and kept["knives"] == ["Knife"] and "Sofa" in kept["furniture"]
    assert conn.execute("SELECT categories FROM keqa.linked_clauses WHERE relation = 'UsedFor' "
                        "AND phrase_norm = 'cut food'").fetchone() == (["ButterKnife", "Knife"],)
    # every kept clause is kept, under its relation's name as programs write it
    assert conn.execute("SELECT count(*) FROM keqa.linked_clauses").fetchone()[0] == conn.execute(
        "SELECT count(DISTINCT (relation, phrase_norm)) FROM keqa.kg_curated_clauses WHERE verdict = 'keep'").fetchone()[0]


def test_programs_read_the_kept_link_and_a_changed_graph_forgets_it(conn, room):
    """A program's phrase is read from keqa.linked_names (a row changed here changes the answer), a
    phrase with no row links anew, and any change to a table linking reads empties the kept rows
    until keqa.link_phrases fills them again."""
    conn.execute("SELECT set_config('keqa.room', %s, true)", (ROOM,))
    tables = conn.execute("SELECT cardinality(keqa.objects_named('tables'))").fetchone()[0]
    seats = conn.execute("SELECT keqa.objects_with('IsA', 'seat', 1)").fetchone()[0]
    assert tables >= 3 and len(seats) >= 2
    try:
        conn.execute("UPDATE keqa.linked_names SET categories = '{Desk}' WHERE phrase_norm = 'tables'")
        assert conn.execute("SELECT cardinality(keqa.objects_named('the tables'))").fetchone()[0] == \
            conn.execute("SELECT cardinality(keqa.objects_named('desk'))").fetchone()[0] < tables
        conn.execute("DELETE FROM keqa.linked_names WHERE phrase_norm = 'tables'")
        assert conn.execute("SELECT cardinality(keqa.objects_named('tables'))").fetchone()[0] == tables
        conn.execute("UPDATE keqa.category_forms SET kind = kind WHERE form = 'mug'")
        assert conn.execute("SELECT (SELECT count(*) FROM keqa.linked_names) + (SELECT count(*) FROM keqa.linked_clauses)"
                            ).fetchone()[0] == 0
        assert conn.execute("SELECT cardinality(keqa.objects_named('tables'))").fetchone()[0] == tables
        assert conn.execute("SELECT keqa.objects_with('IsA', 'seat', 1)").fetchone()[0] == seats
        assert conn.execute("SELECT keqa.link_phrases()").fetchone()[0] > 2000
        assert conn.execute("SELECT categories FROM keqa.linked_names WHERE phrase_norm = 'tables'").fetchone() == \
            (sorted(TABLES),)
    finally:
        conn.rollback()
