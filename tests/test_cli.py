"""The command line: help everywhere, real output, and clear errors instead of tracebacks."""

from __future__ import annotations

import os
import subprocess
import tempfile
from pathlib import Path

import pytest

from conftest import KEQA


def keqa(*args, env=None, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([*KEQA, *args], capture_output=True, text=True,
                          env=dict(os.environ, **(env or {})), timeout=300, **kw)


def commands():
    """Every command path of the CLI, from the typer app itself."""
    from typer.main import get_command

    from keqa.cli import app

    def walk(cmd, path):
        yield path
        for name, sub in getattr(cmd, "commands", {}).items():
            yield from walk(sub, path + [name])

    return list(walk(get_command(app), []))


@pytest.mark.parametrize("path", commands(), ids=lambda p: " ".join(p) or "keqa")
def test_every_command_has_help(path):
    done = keqa(*path, "--help")
    assert done.returncode == 0, done.stderr
    assert "Usage" in done.stdout


def test_no_arguments_shows_help():
    done = keqa()
    assert "Usage" in done.stdout + done.stderr and "Traceback" not in done.stderr


def test_demo_prints_real_lookups(db_url):
    done = keqa("demo")
    assert done.returncode == 0, done.stderr
    out = done.stdout
    assert "word_to_knowledge_graph_entity('a game')" in out and "/c/en/game" in out
    assert "Knife: knife -UsedFor-> cut food" in out
    assert "BasketBall: basketball -IsA-> ball -IsA-> game equipment" in out
    assert "SaltShaker" in out and "PaperTowelRoll" in out
    assert "Questions in FloorPlan28_v3" in out and "SELECT cardinality(keqa.objects_named('apples'))" in out


def test_kg_link_and_query(db_url):
    done = keqa("kg", "link", "the apples")
    assert done.returncode == 0 and "/c/en/apple" in done.stdout and "Apple" in done.stdout
    done = keqa("kg", "query", "UsedFor", "cut food")
    assert done.returncode == 0 and "Knife" in done.stdout
    done = keqa("kg", "query", "IsA", "game equipment", "--hops", "2")
    assert "BasketBall" in done.stdout


@pytest.mark.parametrize("phrase", ["it's \"quoted\"", "back\\slash\\", "x" * 10_000, "'); DROP TABLE keqa.kg_edges; --"])
def test_odd_phrases_are_answered_not_crashed(db_url, phrase):
    done = keqa("kg", "link", phrase)
    assert done.returncode == 0, done.stderr
    assert "Traceback" not in done.stderr
    if phrase.startswith("it's"):   # "quoted", a form of "quote": linking forgives form
        assert "/c/en/quote (lemma: 'quote')" in done.stdout
    else:
        assert "(none close)" in done.stdout


def test_db_psql_has_the_search_path(db_url):
    done = keqa("db", "psql", "-X", "-c", r"\dx", "-c", "SELECT word_to_knowledge_graph_entity('a game')",
                "-c", "SHOW search_path")
    assert done.returncode == 0, done.stderr
    assert "keqa" in done.stdout and "age" in done.stdout and "/c/en/game" in done.stdout
    assert "keqa,public,ag_catalog" in done.stdout
    done = keqa("db", "psql", "-X", "-c", r"\df keqa.word_to*")
    assert "word_to_scene_object_category" in done.stdout
    cypher = ("SELECT * FROM cypher('keqa_kg', $$ MATCH (k:Entity)-[:UsedFor]->(:Entity {uri: '/c/en/cut_food'}) "
              "RETURN k.uri $$) AS (uri agtype)")
    done = keqa("db", "psql", "-X", "-c", cypher)
    assert done.returncode == 0 and "/c/en/knife" in done.stdout, done.stderr


DOWN = {"KEQA_DATABASE_URL": "postgresql://postgres@127.0.0.1:1/keqa"}


@pytest.mark.parametrize("args", [["kg", "stats"], ["db", "migrate"], ["db", "status"], ["demo"],
                                  ["kg", "link", "a game"], ["kg", "export", "/tmp/keqa-never.nt"]])
def test_database_down_is_a_clear_error(args):
    done = keqa(*args, env=DOWN)
    assert done.returncode == 3, done.stdout + done.stderr
    assert "cannot connect to PostgreSQL" in done.stderr and "Traceback" not in done.stderr


def test_garbage_database_url_is_a_clear_error():
    done = keqa("kg", "stats", env={"KEQA_DATABASE_URL": "this is not a url"})
    assert done.returncode != 0 and "Traceback" not in done.stderr and "KEQA_DATABASE_URL" in done.stderr


@pytest.mark.parametrize("args, message", [
    (["kg", "import", "--source", "wikipedia"], "unknown ConceptNet subset wikipedia"),
    (["kg", "export", "/tmp/graph.xyz"], "unknown RDF format"),
    (["kg", "query", "NoSuchRelation", "cut food"], "unknown relation"),
    (["kg", "query", "UsedFor", "xqzvjkq"], "no knowledge-graph entity is close"),
    (["db", "migrate", "--to", "0099_nope"], "no migration step"),
])
def test_bad_input_is_a_clear_error(db_url, args, message):
    done = keqa(*args)
    assert done.returncode != 0
    assert message in done.stderr and "Traceback" not in done.stderr


def test_missing_data_file_names_it(db_url, tmp_path):
    done = keqa("kg", "import", env={"KEQA_DATA_DIR": str(tmp_path)})
    assert done.returncode == 4
    assert "thor_type_aliases.tsv" in done.stderr or "ithor_object_types_summary.json" in done.stderr
    assert "KEQA_DATA_DIR" in done.stderr and "Traceback" not in done.stderr
    status = keqa("data", "status", env={"KEQA_DATA_DIR": str(tmp_path)})
    assert status.returncode == 4 and "missing" in status.stdout


def test_server_start_stop_status_keeps_data():
    """A second keqa home: its own embedded server, started, stopped and started again."""
    home = Path(tempfile.mkdtemp(prefix="keqa-test-lifecycle-"))
    env = {"KEQA_HOME": str(home)}
    try:
        assert keqa("db", "status", env=env).returncode == 3
        assert keqa("db", "start", env=env).returncode == 0
        assert keqa("db", "status", env=env).returncode == 0
        url = keqa("db", "url", env=env).stdout.strip()
        assert url.startswith("postgresql://") and "/keqa" in url
        done = keqa("db", "psql", "-X", "-c", "CREATE TABLE kept (n int); INSERT INTO kept VALUES (42)", env=env)
        assert done.returncode == 0, done.stderr
        assert "stopped" in keqa("db", "stop", env=env).stdout
        stopped = keqa("db", "status", env=env)
        assert stopped.returncode == 3 and "stopped" in stopped.stdout
        assert "not running" in keqa("db", "stop", env=env).stdout
        done = keqa("db", "psql", "-X", "-At", "-c", "SELECT n FROM kept", env=env)  # starts it again
        assert done.stdout.strip() == "42"
    finally:
        keqa("db", "stop", env=env)
        subprocess.run(["rm", "-rf", str(home)])
