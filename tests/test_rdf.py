"""RDF export and import round-trip: N-Triples, Turtle and JSON-LD, through rdflib."""

from __future__ import annotations

import subprocess

import psycopg
import pytest
import rdflib

from conftest import KEQA
from keqa.db import fresh_database, migrate
from keqa.errors import BadInput
from keqa.kg import importer, rdf


def triples(path, fmt=None) -> set:
    g = rdflib.Graph()
    g.parse(str(path), format=rdf.rdf_format(path, fmt))
    return set(g)


@pytest.mark.parametrize("suffix", ["nt", "ttl", "jsonld"])
def test_export_writes_the_keqa_graph(conn, tmp_path, suffix):
    path = tmp_path / f"kg.{suffix}"
    n = rdf.export(conn, path)
    got = triples(path)
    assert len(got) == n
    edges = {t for t in got if str(t[1]).startswith(rdf.CONCEPTNET + "/r/")}
    restricted = conn.execute("SELECT count(*) FROM keqa.kg_edges WHERE restricted").fetchone()[0]
    assert len(edges) == restricted
    knife = rdflib.URIRef(rdf.CONCEPTNET + "/c/en/knife")
    assert (knife, rdflib.URIRef(rdf.CONCEPTNET + "/r/UsedFor"), rdflib.URIRef(rdf.CONCEPTNET + "/c/en/cut_food")) in got
    assert (rdflib.URIRef(rdf.KEQA + "category/Knife"), rdflib.URIRef(rdf.KEQA + "denotes"), knife) in got


def test_round_trip_through_a_second_database(db_url, conn, tmp_path):
    """Export, import into an empty database, export again: the same triples."""
    first = tmp_path / "first.ttl"
    rdf.export(conn, first)
    other = fresh_database(db_url, "keqa_rdf")
    migrate.migrate(other)
    with psycopg.connect(other) as c2:
        importer.import_graph(c2, rdf.read_edges(first), progress=False)
        c2.commit()
        second = tmp_path / "second.nt"
        rdf.export(c2, second)
        assert c2.execute("SELECT count(*) FROM keqa.kg_edges WHERE NOT restricted").fetchone()[0] == 0
    assert triples(first) == triples(second)


def test_cli_export_and_import(db_url, tmp_path):
    path = tmp_path / "graph.jsonld"
    done = subprocess.run([*KEQA, "kg", "export", str(path)], capture_output=True, text=True)
    assert done.returncode == 0 and "triples" in done.stdout, done.stderr
    other = fresh_database(db_url, "keqa_rdf_cli")
    import os

    env = dict(os.environ, KEQA_DATABASE_URL=other)
    done = subprocess.run([*KEQA, "kg", "import", "--rdf", str(path), "--quiet", "--no-age"], env=env,
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    with psycopg.connect(other) as c2:
        assert c2.execute("SELECT keqa.categories_with_knowledge('UsedFor', '/c/en/cut_food')").fetchall() == [("Knife",)]


def test_bad_rdf_input_is_a_clear_error(tmp_path):
    with pytest.raises(BadInput, match="unknown RDF format"):
        rdf.rdf_format(tmp_path / "graph.xyz")
    broken = tmp_path / "broken.ttl"
    broken.write_text("<http://conceptnet.io/c/en/knife> <http://conceptnet.io/r/UsedFor> oops .\n")
    with pytest.raises(BadInput, match="cannot parse"):
        list(rdf.read_edges(broken))
    done = subprocess.run([*KEQA, "kg", "import", "--rdf", str(tmp_path / "missing.nt")], capture_output=True, text=True)
    assert done.returncode != 0 and "not found" in done.stderr and "Traceback" not in done.stderr


def test_an_import_that_would_empty_the_graph_is_refused(db_url, tmp_path):
    """Issue 14.4: an empty (or foreign) RDF file replaced the graph with nothing and exited 0. It is
    refused, the graph kept, unless asked with --replace; so is one that keeps under a tenth of it."""
    import os

    other = fresh_database(db_url, "keqa_rdf_empty")
    migrate.migrate(other)
    with psycopg.connect(other) as c:
        importer.import_graph(c, sources=("aloof",), progress=False)
        before = c.execute("SELECT count(*) FROM keqa.kg_edges").fetchone()[0]
    empty, foreign = tmp_path / "e.nt", tmp_path / "foreign.nt"
    empty.write_text("")
    foreign.write_text("<http://example.org/a> <http://example.org/b> <http://example.org/c> .\n")
    env = dict(os.environ, KEQA_DATABASE_URL=other)
    for path in (empty, foreign):
        done = subprocess.run([*KEQA, "kg", "import", "--rdf", str(path), "--quiet", "--no-age"], env=env,
                              capture_output=True, text=True)
        assert done.returncode == 2, (done.stdout, done.stderr)
        assert "would leave the knowledge graph with 0 edges" in done.stderr and "--replace" in done.stderr
        assert "Traceback" not in done.stderr
        with psycopg.connect(other) as c:
            assert c.execute("SELECT count(*) FROM keqa.kg_edges").fetchone()[0] == before
    one = [importer.RawEdge("/c/en/knife", "/r/UsedFor", "/c/en/cut_food", "rdf")]
    with psycopg.connect(other) as c:
        with pytest.raises(BadInput, match="1 edges, under a tenth"):
            importer.import_graph(c, one, progress=False)
        c.rollback()
        importer.import_graph(c, one, progress=False, replace=True)
        assert c.execute("SELECT count(*) FROM keqa.kg_edges").fetchone()[0] == 1
    done = subprocess.run([*KEQA, "kg", "import", "--rdf", str(empty), "--quiet", "--no-age", "--replace"], env=env,
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    with psycopg.connect(other) as c:
        assert c.execute("SELECT count(*) FROM keqa.kg_edges").fetchone()[0] == 0
