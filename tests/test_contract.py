"""The error contract of the command line, as a table: every command of the README's command table,
run with bad values, says one line (and a hint) on stderr and exits 2 (bad input), 3 (database
unreachable) or 4 (source data missing); never a traceback, and nothing is lost.

Issue 14.9: fourteen of these were tracebacks, exit 1, or a wrong default taken silently."""

from __future__ import annotations

import os
import re
import subprocess
from pathlib import Path

import psycopg
import pytest

from conftest import KEQA

README = Path(__file__).resolve().parent.parent / "README.md"
DOWN = {"KEQA_DATABASE_URL": "postgresql://postgres@127.0.0.1:1/keqa"}
GARBAGE = {"KEQA_DATABASE_URL": "this is not a url"}
BAD_HOME = {"KEQA_HOME": "/etc/hostname"}
NO_FILE = "/etc/hostname/x"          # a path under a file: no one, root included, can write it
BAD_JSONL = "BAD_JSONL"              # replaced by a malformed JSONL file of the test's own
CORRUPT_HOME = "CORRUPT_HOME"        # replaced by a keqa home whose server cannot start
NO_RAY = "NO_RAY"                    # replaced by a folder whose package ray fails to import, as if not installed

# (command path, its bad arguments, environment, exit code, what stderr says). Rows marked db need the
# test session's database (migrated, with the knowledge graph); the others fail before any database.
CASES = [
    (["demo"], [], DOWN, 3, "cannot connect to PostgreSQL"),
    (["demo"], [], GARBAGE, 2, "KEQA_DATABASE_URL is not a valid PostgreSQL URL"),
    (["db", "start"], [], BAD_HOME, 2, "is not a usable folder"),
    (["db", "start"], [], {"KEQA_HOME": CORRUPT_HOME}, 3, "could not start the embedded PostgreSQL"),
    (["db", "stop"], [], BAD_HOME, 2, "is not a usable folder"),
    (["db", "status"], [], BAD_HOME, 2, "is not a usable folder"),
    (["db", "status"], [], DOWN, 3, "cannot connect to PostgreSQL"),
    (["db", "url"], [], BAD_HOME, 2, "is not a usable folder"),
    (["db", "psql"], [], DOWN, 3, "cannot connect to PostgreSQL"),
    (["db", "migrate"], ["--to", "nosuchstep"], {}, 2, "no migration step 'nosuchstep'"),
    (["db", "migrate"], [], GARBAGE, 2, "KEQA_DATABASE_URL is not a valid PostgreSQL URL"),
    (["db", "rollback"], ["--to", "0008_reader_role", "--all"], DOWN, 2, "--to and --all"),
    (["db", "rollback"], ["--to", "nosuchstep"], DOWN, 2, "no migration step 'nosuchstep'"),
    (["kg", "import"], ["--source", "wikipedia"], {}, 2, "unknown ConceptNet subset wikipedia"),
    (["kg", "import"], ["--rdf", "/nonexistent/e.nt"], DOWN, 4, "RDF file /nonexistent/e.nt not found"),
    (["kg", "export"], ["/nonexistent/x.nt"], DOWN, 2, "there is no folder /nonexistent"),
    (["kg", "export"], [NO_FILE + ".nt"], DOWN, 2, "/etc/hostname is not a directory"),
    (["kg", "export"], ["/tmp/graph.xyz"], DOWN, 2, "unknown RDF format"),
    (["kg", "stats"], [], GARBAGE, 2, "KEQA_DATABASE_URL is not a valid PostgreSQL URL"),
    (["kg", "curate", "propose"], ["--out", NO_FILE + ".tsv"], DOWN, 2, "/etc/hostname is not a directory"),
    (["kg", "curate", "load"], [], DOWN, 3, "cannot connect to PostgreSQL"),
    (["kg", "curate", "show"], ["cut food", "-r", "UsedFor"], DOWN, 3, "cannot connect to PostgreSQL"),
    (["kg", "link"], ["a game"], DOWN, 3, "cannot connect to PostgreSQL"),
    (["kg", "link"], ["cut food", "-r", "NoSuchRelation"], "db", 2, "unknown relation"),
    (["kg", "query"], ["UsedFor", "cut food", "--hops", "0"], {}, 2, "--hops"),
    (["kg", "query"], ["NoSuchRelation", "cut food"], "db", 2, "unknown relation"),
    (["kg", "cypher"], ["RETURN 1 $keqa$"], DOWN, 2, "may not contain $keqa$"),
    (["kg", "cypher"], ["MATCH (n) RETURN nosuchfn(n)"], "db", 2, "the Cypher query failed: function nosuchfn"),
    (["kg", "cypher"], ["MATCH (n:Entity) RETURN n.uri LIMIT 1", "--columns", ","], DOWN, 2, "--columns names no"),
    (["data", "status"], [], {"KEQA_DATA_DIR": "EMPTY_DIR"}, 4, "source data file"),
    (["data", "fetch"], ["--dest", NO_FILE], {}, 2, "/etc/hostname is not a directory"),
    (["scenes", "load"], ["-f", "30-26"], {}, 2, "the range 30-26 holds no FloorPlan"),
    (["scenes", "load"], ["-f", ","], {}, 2, "no FloorPlan in ','"),
    (["scenes", "load"], ["-f", "500"], {}, 2, "unknown FloorPlan '500'"),
    (["scenes", "priors"], [], DOWN, 3, "cannot connect to PostgreSQL"),
    (["scenes", "show"], ["kitchen"], DOWN, 2, "unknown room 'kitchen'"),
    (["scenes", "show"], ["FloorPlan2_v0", "-r", "under"], DOWN, 2, "unknown relation under"),
    (["scenes", "stats"], [], DOWN, 3, "cannot connect to PostgreSQL"),
    (["dataset", "generate"], ["--subset", "squad"], {}, 2, "unknown subset 'squad'"),
    (["dataset", "generate"], ["--subset", "keqa", "--out", NO_FILE + ".jsonl"], DOWN, 2, "cannot write"),
    (["dataset", "generate"], ["--subset", "keqa", "--workers", "0"], {}, 2, "--workers"),
    (["dataset", "stats"], [], DOWN, 3, "cannot connect to PostgreSQL"),
    (["dataset", "show"], ["FloorPlan999_v0"], "db", 2, "no questions for room"),
    (["ask"], ["How many apples are there?", "--scene", "FloorPlan999_v0"], "db", 2, "unknown room FloorPlan999_v0"),
    (["ask"], ["How many apples are there?", "--scene", "FloorPlan1_v0", "--beam", "0"], {}, 2, "--beam"),
    # words the program would leave out are refused before any database; a word read as an object's
    # name is refused once the database says no object is called so
    (["ask"], ["How many apples are near the sink in zorblax?", "--scene", "FloorPlan1_v0"], DOWN, 2,
     "could not read the word 'zorblax'"),
    (["ask"], ["How many zorblax are near the sink?", "--scene", "FloorPlan1_v0"], "db", 2, "'zorblax'"),
    (["serve"], [], BAD_HOME, 2, "is not a usable folder"),
    (["serve"], [], DOWN, 3, "cannot connect to PostgreSQL"),
    (["train", "synth"], ["--model", "gpt"], DOWN, 2, "unknown model 'gpt'"),
    (["train", "synth"], ["--out", NO_FILE + ".pt"], DOWN, 2, "cannot write"),
    (["train", "synth"], ["--epochs", "0"], {}, 2, "--epochs"),
    (["eval", "synth"], ["--subset", "squad"], "db", 2, "unknown subset 'squad'"),
    (["eval", "synth"], [], DOWN, 3, "cannot connect to PostgreSQL"),
    (["eval", "paraphrases"], ["/etc/passwd"], {}, 2, "/etc/passwd:1 is not JSON"),
    (["eval", "paraphrases"], [BAD_JSONL], {}, 2, ":2 is not a robustness pair"),
    (["eval", "paraphrases"], ["/nonexistent.jsonl"], {}, 2, "no file /nonexistent.jsonl"),
    (["env", "render"], ["--scene", "FloorPlan26_v0", "--out", NO_FILE], DOWN, 2, "/etc/hostname is not a directory"),
    (["env", "render"], ["--scene", "FloorPlan26_v0", "--pose", "nan,0,0,0"], DOWN, 2, "is not x,z,yaw,horizon"),
    (["env", "render"], ["--scene", "FloorPlan26_v0", "--fov", "nan"], DOWN, 2, "--fov nan"),
    (["env", "render"], ["--scene", "FloorPlan26_v0", "--env", "unity"], DOWN, 2, "unity"),
    (["env", "reachable"], ["--scene", "FloorPlan26_v0", "--grid", "nan"], DOWN, 2, "--grid nan is out of range"),
    (["env", "reachable"], ["--scene", "FloorPlan26_v0", "--grid", "100"], DOWN, 2, "--grid 100 is out of range"),
    (["env", "reachable"], ["--scene", "FloorPlan26_v0", "--grid", "0.001"], DOWN, 2, "--grid 0.001 is out of range"),
    (["scan"], [], DOWN, 2, "a scan needs --scene ROOM, or --resume RUN"),
    (["scan"], ["--scene", "FloorPlan26_v0", "--voxel", "0"], DOWN, 2, "voxel"),
    (["scan"], ["--scene", "FloorPlan26_v0", "--perception-flag", "nokey"], DOWN, 2, "nokey"),
    (["memory", "list"], [], DOWN, 3, "cannot connect to PostgreSQL"),
    (["memory", "episode"], ["1", "--png", "/tmp/episode.png"], DOWN, 3, "cannot connect to PostgreSQL"),
    (["eval", "explore"], ["--rooms", "0"], {}, 2, "--rooms"),
    (["eval", "explore"], ["--markdown", NO_FILE + ".md"], DOWN, 2, "/etc/hostname is not a directory"),
    (["eval", "explore"], ["--csv", NO_FILE + ".csv"], DOWN, 2, "/etc/hostname is not a directory"),
    (["eval", "explore"], ["--name", "nothing-recorded", "--score-only"], "db", 2, "no episodes recorded"),
    (["eval", "explore"], ["--address", "auto"], DOWN, 2, "--address names a Ray cluster"),
    (["eval", "explore"], ["--backend", "spark"], DOWN, 2, "unknown backend 'spark'"),
    (["eval", "explore"], ["--backend", "ray"], {"PYTHONPATH": NO_RAY, **DOWN}, 2, "needs Ray, which is not"),
    (["eval", "paper"], ["--rooms", "some"], DOWN, 2, "--rooms is a number of test rooms or 'all'"),
    (["eval", "paper"], ["--parts", "gt,nothing"], DOWN, 2, "--parts takes gt, learned, agents, turns"),
    (["eval", "paper"], ["--out", NO_FILE], DOWN, 2, "/etc/hostname is not a directory"),
    (["eval", "paper"], ["--score-only"], DOWN, 3, "cannot connect to PostgreSQL"),
    (["eval", "paper"], ["--name", "nothing-recorded", "--score-only"], "db", 2, "no episodes recorded"),
    (["eval", "turns"], ["--markdown", NO_FILE + ".md"], DOWN, 2, "/etc/hostname is not a directory"),
    (["eval", "turns"], ["--turns", "0"], {}, 2, "--turns"),
    (["eval", "turns"], ["--subset", "squad"], DOWN, 2, "unknown subset 'squad'"),
    (["eval", "turns"], ["--policy", "full", "--name", "contract"], "db", 2, "need an exploring policy"),
    (["eval", "agents"], ["--agents", "1,6"], DOWN, 2, "--agents counts are 1 to 5"),
    (["eval", "agents"], ["--agents", "two"], DOWN, 2, "--agents is a list of agent counts"),
    (["eval", "agents"], ["--markdown", NO_FILE + ".md"], DOWN, 2, "/etc/hostname is not a directory"),
    (["eval", "agents"], ["--policy", "full", "--name", "contract"], "db", 2, "several agents explore with a planner"),
    (["eval", "agents"], ["--name", "nothing-recorded", "--score-only"], "db", 2, "no episodes recorded"),
    (["ask"], ["How many towels?", "--scene", "FloorPlan26_v0", "--explore", "--agents", "6"], DOWN, 2,
     "--agents is 1 to 5, not 6"),
    (["memory", "show"], ["nosuchrun"], "db", 2, "nosuchrun"),
    (["memory", "export"], ["1", "--ply", NO_FILE + ".ply"], DOWN, 2, "/etc/hostname is not a directory"),
    (["memory", "topdown"], ["1", "--png", NO_FILE + ".png"], DOWN, 2, "/etc/hostname is not a directory"),
    (["eval", "memory"], ["--perception", "telepathy"], DOWN, 2, "telepathy"),
    (["eval", "memory"], ["--voxel", "nan"], DOWN, 2, "voxel"),
    (["train", "segmentation"], ["--size", "0"], DOWN, 2, "network input size 0 is not usable"),
    (["train", "segmentation"], ["--out", NO_FILE + ".pt"], DOWN, 2, "cannot write"),
    (["eval", "segmentation"], ["--rooms", "0"], {}, 2, "--rooms"),
]


def readme_commands() -> set[tuple[str, ...]]:
    """The command paths of the README's command table ("keqa db start | stop" is two)."""
    paths = set()
    for line in README.read_text().splitlines():
        if not line.startswith("| `keqa"):
            continue
        first = re.split(r"(?<!\\)\|", line)[1]
        for segment in re.findall(r"`([^`]*)`", first):
            words = segment.replace("\\|", "|").split()
            assert words[0] == "keqa", segment
            path, i = [], 1
            while i < len(words) and re.fullmatch(r"[a-z]+", words[i]):
                path.append(words[i])
                i += 1
            paths.add(tuple(path))
            while i + 1 < len(words) and words[i] == "|":
                paths.add(tuple(path[:-1] + [words[i + 1]]))
                i += 2
    return paths


def test_the_table_covers_every_command_of_the_readme():
    covered = {tuple(path) for path, *_ in CASES}
    listed = readme_commands()
    assert len(listed) >= 35
    assert listed - covered == set()


@pytest.fixture(scope="module")
def places(tmp_path_factory):
    root = tmp_path_factory.mktemp("contract")
    bad = root / "bad.jsonl"
    bad.write_text('{"room": "FloorPlan26_v0", "subset": "keqa", "type": "counting", "canonical": "x", '
                   '"paraphrase": "How many apples?", "answer": 1}\n{"room": "FloorPlan26_v0"}\n')
    empty = root / "empty"
    empty.mkdir()
    home = root / "home"
    (home / "postgres18").mkdir(parents=True)
    (home / "postgres18" / "PG_VERSION").write_text("not a version\n")
    shadow = root / "no-ray"
    (shadow / "ray").mkdir(parents=True)
    (shadow / "ray" / "__init__.py").write_text("raise ImportError(\"No module named 'ray'\")\n")
    return {BAD_JSONL: str(bad), "EMPTY_DIR": str(empty), CORRUPT_HOME: str(home), NO_RAY: str(shadow)}


@pytest.mark.parametrize("path, args, env, code, message", CASES,
                         ids=[" ".join(c[0] + c[1])[:60] for c in CASES])
def test_bad_values_give_one_line_a_hint_and_the_contracts_exit_code(request, places, path, args, env, code,
                                                                      message):
    if env == "db":
        request.getfixturevalue("db_url")
        env = {}
    args = [places.get(a, a) for a in args]
    env = dict(os.environ, **{k: places.get(v, v) for k, v in env.items()})
    done = subprocess.run([*KEQA, *path, *args], capture_output=True, text=True, env=env, timeout=300)
    lines = done.stderr.strip().splitlines()
    assert done.returncode == code, (done.returncode, done.stdout[-500:], done.stderr[-1500:])
    assert "Traceback" not in done.stderr, done.stderr
    if path == ["data", "status"]:   # a status table on stdout: the files missing, then the exit code
        assert message in done.stdout.replace("\n", " ") or "missing" in done.stdout
        return
    assert lines and lines[0].startswith("error: ") and message in lines[0], done.stderr
    assert len(lines) <= 2 and (len(lines) == 1 or lines[1].startswith("  hint: ")), done.stderr


def test_a_refused_rollback_loses_nothing(db_url):
    """`db rollback --to X --all` rolled everything back; now it is refused before it connects."""
    with psycopg.connect(db_url) as conn:
        before = conn.execute("SELECT count(*) FROM keqa.kg_edges").fetchone()[0]
    done = subprocess.run([*KEQA, "db", "rollback", "--to", "0008_reader_role", "--all"], capture_output=True,
                          text=True)
    assert done.returncode == 2 and "Traceback" not in done.stderr
    with psycopg.connect(db_url) as conn:
        assert conn.execute("SELECT count(*) FROM keqa.kg_edges").fetchone()[0] == before > 0
