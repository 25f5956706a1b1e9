"""The extension's pg_regress tests (tests/regress/sql against tests/regress/expected).

On the embedded PostgreSQL 18 with its own pg_regress, and on Debian's PostgreSQL 15 through
``make installcheck``, the way a user with a system server runs them.
"""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import psycopg
import pytest

from keqa.db import extension

from conftest import KEQA, PG15_BIN, REPO

REGRESS = REPO / "tests" / "regress"
TESTS = sorted(p.stem for p in (REGRESS / "sql").glob("*.sql"))


def _diffs(outdir: Path) -> str:
    diffs = outdir / "regression.diffs"
    return diffs.read_text() if diffs.exists() else ""


def test_every_sql_file_has_its_expected_output():
    assert TESTS == sorted(p.stem for p in (REGRESS / "expected").glob("*.out"))
    assert {"extension", "linking", "knowledge", "spatial", "scene_graph", "curated"} <= set(TESTS)


def test_pg_regress_on_embedded_postgres_18(db_url, tmp_path):
    from keqa.db import server

    outdir = tmp_path / "regress"
    outdir.mkdir()
    os.chmod(tmp_path, 0o777)
    os.chmod(outdir, 0o777)
    info = psycopg.conninfo.conninfo_to_dict(db_url)
    pg_regress = server.bin_directory().parent / "lib/pgxs/src/test/regress/pg_regress"
    result = subprocess.run(
        [str(pg_regress), f"--bindir={server.bin_directory()}", f"--inputdir={REGRESS}",
         f"--outputdir={outdir}", "--use-existing", f"--dbname={info['dbname']}",
         f"--host={info['host']}", "--user=postgres", *TESTS],
        capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + _diffs(outdir)
    assert f"All {len(TESTS)} tests passed" in result.stdout


@pytest.mark.pg15
def test_make_installcheck_on_postgresql_15(pg15, tmp_path):
    """keqa migrates and loads a PostgreSQL 15 through KEQA_DATABASE_URL, then PGXS runs the tests."""
    env = dict(os.environ, KEQA_DATABASE_URL=pg15)
    for command in (["db", "migrate"], ["kg", "import", "--quiet"]):
        done = subprocess.run([*KEQA, *command], env=env, capture_output=True, text=True)
        assert done.returncode == 0, done.stdout + done.stderr
    assert "Apache AGE is not available on this server" in done.stdout  # said clearly, and carried on

    with psycopg.connect(pg15) as conn:
        assert conn.info.server_version // 10000 == 15
        assert conn.execute("SELECT extversion FROM pg_extension WHERE extname = 'keqa'").fetchone()[0] \
            == extension.default_version()
        assert conn.execute("SELECT keqa.word_to_knowledge_graph_entity('a game')").fetchone()[0] == "/c/en/game"

    info = psycopg.conninfo.conninfo_to_dict(pg15)
    outdir = tmp_path / "results"
    outdir.mkdir()
    os.chmod(tmp_path, 0o777)
    os.chmod(outdir, 0o777)
    check = subprocess.run(
        ["make", "-C", str(REPO / "extensions/keqa"), "installcheck", f"PG_CONFIG={PG15_BIN / 'pg_config'}",
         "KEQA_REGRESS_DB=keqa", f"KEQA_REGRESS_OUT={outdir}"],
        env=dict(os.environ, PGHOST=info["host"], PGPORT=info["port"], PGUSER="postgres"),
        capture_output=True, text=True)
    assert check.returncode == 0, check.stdout + check.stderr + _diffs(outdir)
