"""The imported knowledge graph holds real ConceptNet facts, merged and filtered as designed."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time

import psycopg
import pytest

from conftest import KEQA
from keqa.db import fresh_database, migrate
from keqa.kg import age, importer
from keqa.kg.conceptnet import RawEdge, relation_uri, term_uri
from keqa.kg.stats import graph_stats


def one(conn, query, *args):
    return conn.execute(query, args).fetchone()[0]


def test_the_papers_examples(conn):
    assert one(conn, "SELECT keqa.word_to_knowledge_graph_entity('a game')") == "/c/en/game"
    assert one(conn, "SELECT array_agg(c) FROM keqa.categories_with_knowledge('UsedFor', "
                     "keqa.word_to_knowledge_graph_entity('cut food')) c") == ["Knife"]
    # basketball IsA ball IsA game equipment: found with two hops, not with one.
    two = [r[0] for r in conn.execute("SELECT keqa.categories_with_knowledge('IsA', '/c/en/game_equipment', 2)")]
    assert "BasketBall" in two
    assert not one(conn, "SELECT keqa.category_has_knowledge('BasketBall', 'IsA', '/c/en/game_equipment', 1)")
    path = one(conn, "SELECT path FROM keqa.knowledge_paths('IsA', '/c/en/game_equipment', 2) WHERE category = 'BasketBall'")
    assert path == "BasketBall: basketball -IsA-> ball -IsA-> game equipment"


def test_sources_are_merged_with_their_weights(conn):
    sources = conn.execute("""
        SELECT s.source, s.weight FROM keqa.kg_edges e JOIN keqa.kg_edge_sources s USING (edge_id)
         WHERE e.head = '/c/en/knife' AND e.relation = '/r/UsedFor' AND e.tail = '/c/en/cut_food'
         ORDER BY 1""").fetchall()
    assert [s for s, _ in sources] == ["aloof", "cn100k"]
    assert dict(sources)["cn100k"] is None  # cn100k carries no weights; aloof's is kept
    assert one(conn, "SELECT count(*) FROM keqa.kg_edges WHERE head = '/c/en/knife' AND relation = '/r/UsedFor' "
                     "AND tail = '/c/en/cut_food'") == 1
    # twc's lowercase relations and aloof's sense-tagged URIs (/c/en/basketball/n) are the same /r/IsA edge.
    assert one(conn, """SELECT array_agg(source ORDER BY source) FROM keqa.kg_edge_sources s JOIN keqa.kg_edges e
                         USING (edge_id) WHERE e.head = '/c/en/basketball' AND e.relation = '/r/IsA'
                         AND e.tail = '/c/en/ball'""") == ["aloof", "cn100k", "twc"]


def test_normal_form_of_uris_and_relations(conn):
    assert term_uri("a drawer") == "/c/en/drawer" and term_uri("cheese_crisp") == "/c/en/cheese_crisp"
    assert relation_uri("usedfor") == relation_uri("UsedFor") == "/r/UsedFor" and relation_uri("nope") is None
    assert one(conn, "SELECT count(*) FROM keqa.kg_entities WHERE entity !~ '^/c/en/[^/]+$'") == 0
    # Symmetric relations are stored once, in one order, and the view reads them both ways.
    assert one(conn, """SELECT count(*) FROM keqa.kg_edges e JOIN keqa.kg_relations r USING (relation)
                         WHERE r.is_symmetric AND e.head > e.tail""") == 0
    assert one(conn, "SELECT count(*) FROM keqa.kg_edges WHERE head = tail") == 0


def test_wrong_senses_are_left_out(conn):
    rejected = {(h, r, t) for h, r, t in conn.execute("SELECT head, relation, tail FROM keqa.kg_rejected_edges")}
    kept = {(h, r, t) for h, r, t in conn.execute(
        "SELECT head, relation, tail FROM keqa.kg_edges WHERE head IN ('/c/en/apple', '/c/en/watch', "
        "'/c/en/safe', '/c/en/remote') OR tail IN ('/c/en/apple', '/c/en/watch', '/c/en/safe', '/c/en/remote')")}
    # Apple the company; a watch as in "keep watch" (a shift, to see); a safe as in "a safe place".
    for edge in [("/c/en/apple", "/r/IsA", "/c/en/company"), ("/c/en/apple", "/r/UsedFor", "/c/en/computing"),
                 ("/c/en/watch", "/r/IsA", "/c/en/shift"), ("/c/en/television", "/r/UsedFor", "/c/en/watch"),
                 ("/c/en/home", "/r/HasProperty", "/c/en/safe"), ("/c/en/danger", "/r/Antonym", "/c/en/safe")]:
        assert edge in rejected and edge not in kept, edge
    for edge in [("/c/en/apple", "/r/IsA", "/c/en/fruit"), ("/c/en/watch", "/r/UsedFor", "/c/en/tell_time"),
                 ("/c/en/money", "/r/AtLocation", "/c/en/safe"), ("/c/en/remote", "/r/UsedFor", "/c/en/control_tv")]:
        assert edge in kept and edge not in rejected, edge
    # "far away" is never knowledge about the remote control.
    assert one(conn, "SELECT count(*) FROM keqa.kg_edges WHERE '/c/en/remote' IN (head, tail) "
                     "AND (head ~ 'far|distant' OR tail ~ 'far|distant')") == 0


def test_categories_are_linked_through_the_alias_table(conn):
    main = dict(conn.execute("SELECT category, entity FROM keqa.object_categories"))
    assert len(main) == 118
    assert main["Television"] == "/c/en/television" and main["Fridge"] == "/c/en/fridge"
    assert main["ToiletPaperHanger"] is None  # in none of the three subsets (SOURCE.md)
    assert {"Floor", "SinkBasin", "BathtubBasin"} <= set(main)  # types the alias table lacks
    links = set(conn.execute("SELECT category, entity, kind FROM keqa.category_entities"))
    assert ("DeskLamp", "/c/en/lamp", "fallback") in links
    assert not any(c == "SaltShaker" and e == "/c/en/salt" for c, e, _ in links)  # no kind of salt


def test_the_keqa_graph_touches_a_type(conn):
    outside = one(conn, """
        SELECT count(*) FROM keqa.kg_edges e WHERE e.restricted
           AND e.head NOT IN (SELECT ancestor FROM keqa.category_isa_closure)
           AND e.tail NOT IN (SELECT entity FROM keqa.category_entities)""")
    assert outside == 0
    assert one(conn, "SELECT count(*) FROM keqa.kg_edges WHERE restricted AND relation = '/r/RelatedTo'") == 0
    assert one(conn, "SELECT max(hops) FROM keqa.category_isa_closure") == 3


def test_stats_command_prints_the_counts(db_url, conn):
    done = subprocess.run([*KEQA, "kg", "stats", "--json"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    printed = json.loads(done.stdout)
    assert printed == graph_stats(conn)
    assert printed["edges"] == one(conn, "SELECT count(*) FROM keqa.kg_edges")
    assert printed["keqa_graph_edges"] == one(conn, "SELECT count(*) FROM keqa.kg_edges WHERE restricted")
    assert set(printed["edges_by_source"]) == {"cn100k", "twc", "aloof"}
    table = subprocess.run([*KEQA, "kg", "stats"], capture_output=True, text=True)
    assert table.returncode == 0 and "K-EQA graph UsedFor" in table.stdout


def test_age_mirror_answers_cypher(db_url, conn):
    rows = age.cypher(conn, "MATCH (c:Category)-[:DENOTES]->(:Entity)-[:IsA*1..2]->"
                            "(:Entity {uri: '/c/en/game_equipment'}) RETURN DISTINCT c.name", ["name"])
    assert ('"BasketBall"',) in rows
    assert one(conn, "SELECT count(*) FROM keqa_kg.\"UsedFor\"") == \
        one(conn, "SELECT count(*) FROM keqa.kg_edges WHERE restricted AND relation = '/r/UsedFor'")
    done = subprocess.run([*KEQA, "kg", "cypher", "MATCH (k:Entity)-[:UsedFor]->(:Entity {uri: '/c/en/cut_food'}) "
                           "RETURN k.uri", "--columns", "uri"], capture_output=True, text=True)
    assert done.returncode == 0 and '"/c/en/knife"' in done.stdout


def test_nul_bytes_are_refused_clearly(conn):
    with pytest.raises(psycopg.DataError, match="NUL"):
        conn.execute("SELECT keqa.word_to_knowledge_graph_entity(%s)", ("a\x00knife",))


@pytest.fixture(scope="module")
def small_url(db_url):
    """A database of its own with the aloof subset only: quick to re-import."""
    url = fresh_database(db_url, "keqa_kg_small")
    migrate.migrate(url)
    with psycopg.connect(url) as conn:
        importer.import_graph(conn, sources=("aloof",), progress=False)
    return url


def counts(conn) -> dict:
    s = graph_stats(conn)
    return {k: s[k] for k in ("entities", "edges", "keqa_graph_edges", "categories")}


def test_reimport_replaces_the_graph_and_keeps_scenes(small_url):
    with psycopg.connect(small_url) as conn:
        before = counts(conn)
        conn.execute("INSERT INTO keqa.scene_layouts VALUES ('FloorPlan2', 2, 'kitchen', 'train')")
        conn.execute("INSERT INTO keqa.scene_rooms (room_id, layout_id, variant) VALUES ('FloorPlan2_v0', 'FloorPlan2', 0)")
        conn.execute("""INSERT INTO keqa.scene_objects (room_id, object_id, category, box, position, rotation)
                        VALUES ('FloorPlan2_v0', 'Apple|1', 'Apple', cube(ARRAY[0,0,0], ARRAY[0.1,0.1,0.1]),
                                ARRAY[0,0,0], ARRAY[0,0,0])""")
        conn.commit()
        importer.import_graph(conn, sources=("aloof",), progress=False)
        assert counts(conn) == before
        assert one(conn, "SELECT count(*) FROM keqa.scene_objects") == 1
        assert one(conn, "SELECT entity FROM keqa.object_categories WHERE category = 'Apple'") == "/c/en/apple"


def test_a_failed_import_keeps_the_old_graph(small_url):
    with psycopg.connect(small_url) as conn:
        before = counts(conn)
        bad = [RawEdge("/c/en/knife", "/r/UsedFor", "/c/en/cut_food", "rdf"),
               RawEdge("/c/en/knife", "/r/NotARelation", "/c/en/spoon", "rdf")]
        with pytest.raises(psycopg.errors.ForeignKeyViolation):
            importer.import_graph(conn, bad, progress=False, replace=True)   # past the too-small guard
        conn.rollback()
        assert counts(conn) == before


def test_an_interrupted_import_keeps_the_old_graph(small_url):
    with psycopg.connect(small_url) as conn:
        before = counts(conn)
    proc = subprocess.Popen([*KEQA, "kg", "import", "--quiet", "--no-age"],
                            env=dict(os.environ, KEQA_DATABASE_URL=small_url),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(8)  # reading the files, or inside the import's transaction
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, out + err
    assert "interrupted" in err and "Traceback" not in err
    with psycopg.connect(small_url) as conn:
        assert counts(conn) == before


# -- the curated K-EQA graph (keqa/kg/curated/clauses.tsv, migration 0013) -----------------------

def test_the_curated_graph_is_the_recorded_review(conn):
    from keqa.kg import curate

    clauses = curate.read_clauses()
    kept = [c for c in clauses if c.verdict == "keep"]
    counts = curate.curated_counts(conn)
    assert counts["clauses_reviewed"] == len(clauses) and counts["clauses_kept"] == len(kept)
    assert counts["triplets"] == sum(len(c.categories) for c in kept)
    assert all(c.reason for c in clauses)                      # every verdict says why
    # ConceptNet said only the knife; the review added the butter knife.
    cut = [c for c in kept if (c.relation, c.entity) == ("UsedFor", "/c/en/cut_food")]
    assert cut and set(cut[0].categories) == {"Knife", "ButterKnife"} and cut[0].proposed_categories == ("Knife",)
    assert one(conn, "SELECT origin FROM keqa.knowledge_graph_curated WHERE entity = '/c/en/cut_food' "
                     "AND relation = '/r/UsedFor' AND category = 'ButterKnife'") == "review"
    # The examples of edges a person would never use are dropped.
    dropped = {(c.relation, c.proposed_phrase) for c in clauses if c.verdict == "drop"}
    assert {("AtLocation", "store"), ("IsA", "fruit")} <= dropped
    assert one(conn, "SELECT count(*) FROM keqa.knowledge_graph_curated WHERE category = 'Egg' AND relation = "
                     "'/r/HasProperty' AND entity = '/c/en/blue'") == 0


def test_programs_read_the_curated_graph(conn):
    cats = lambda rel, phrase: [c for (c,) in conn.execute("SELECT keqa.curated_categories(%s, %s)", (rel, phrase))]  # noqa: E731
    assert cats("UsedFor", "cut food") == ["ButterKnife", "Knife"]
    assert cats("UsedFor", "cutting food") == ["ButterKnife", "Knife"]       # the same stems
    assert cats("IsA", "fruit") == [] and cats("UsedFor", "zorblax") == []
    assert one(conn, "SELECT keqa.categories_with('UsedFor', 'cut food', 1)") == ["ButterKnife", "Knife"]
    # The raw graph stays for psql users and `keqa kg query`: there ConceptNet says only the knife.
    assert one(conn, "SELECT array_agg(c) FROM keqa.categories_with_knowledge('UsedFor', '/c/en/cut_food') c") \
        == ["Knife"]


def test_a_malformed_review_is_a_clear_error(tmp_path):
    from keqa.errors import BadInput
    from keqa.kg import curate

    bad = tmp_path / "clauses.tsv"
    bad.write_text("\t".join(curate.CLAUSE_COLUMNS) + "\nUsedFor\t/c/en/x\tx\tKnife\tev\tkeep\tx\t\tkept\n")
    with pytest.raises(BadInput, match=r"clauses.tsv:2: a kept clause needs its phrase and its categories"):
        curate.read_clauses(bad)
    bad.write_text("relation\tentity\n")
    with pytest.raises(BadInput, match="columns must be"):
        curate.read_clauses(bad)


def test_curate_commands(db_url, tmp_path):
    out = tmp_path / "candidates.tsv"
    done = subprocess.run([*KEQA, "kg", "curate", "propose", "--out", str(out)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    from keqa.kg import curate

    proposed = {(r.split("\t")[0], r.split("\t")[1]) for r in out.read_text().splitlines()[1:]}
    reviewed = {(c.relation, c.entity) for c in curate.read_clauses()}
    assert proposed == reviewed          # the review covers every candidate the rules propose
    shown = subprocess.run([*KEQA, "kg", "curate", "show", "cut food", "-r", "UsedFor"], capture_output=True, text=True)
    assert shown.returncode == 0 and "ButterKnife" in shown.stdout and "keep" in shown.stdout
    stats = json.loads(subprocess.run([*KEQA, "kg", "stats", "--json"], capture_output=True, text=True).stdout)
    assert stats["curated"]["clauses_kept"] == sum(c.verdict == "keep" for c in curate.read_clauses())
