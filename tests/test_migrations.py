"""Schema migrations and extension upgrades keep every row.

A database at migration step 1 (extension 1.0) holding the real knowledge graph is migrated to the
latest step (the extension's current version), given scene rows, rolled back to step 1 and migrated again; the
knowledge-graph tables are identical, row for row, at every stage.
"""

from __future__ import annotations

import psycopg
import pytest

from keqa.db import extension, fresh_database, migrate
from keqa.kg import importer

FIRST = "0001_knowledge_graph"
KG_TABLES = ["kg_relations", "kg_entities", "kg_edges", "kg_edge_sources", "kg_rejected_edges",
             "object_categories", "category_forms", "category_entities", "category_isa_closure"]


STEP_1_COLUMNS: dict[str, list[str]] = {}


def fingerprint(conn) -> dict[str, tuple[int, str]]:
    """Row count and a digest of every row, per knowledge-graph table, over the columns the table had
    at step 1 (later steps may add columns; they must not change or lose a value)."""
    out = {}
    for table in KG_TABLES:
        if table not in STEP_1_COLUMNS:
            STEP_1_COLUMNS[table] = [c for (c,) in conn.execute(
                "SELECT column_name FROM information_schema.columns WHERE table_schema = 'keqa' "
                "AND table_name = %s ORDER BY ordinal_position", (table,))]
        row = "ROW(" + ", ".join(f"t.{c}" for c in STEP_1_COLUMNS[table]) + ")::text"
        out[table] = conn.execute(
            f"SELECT count(*), md5(coalesce(string_agg({row}, '|' ORDER BY {row}), '')) FROM keqa.{table} t"
        ).fetchone()
    return out


def extension_version(conn) -> str | None:
    row = conn.execute("SELECT extversion FROM pg_extension WHERE extname = 'keqa'").fetchone()
    return row[0] if row else None


def has_function(conn, signature: str) -> bool:
    return conn.execute("SELECT to_regprocedure(%s) IS NOT NULL", (signature,)).fetchone()[0]


def keqa_tables(conn) -> set[str]:
    return {r[0] for r in conn.execute(
        "SELECT table_name FROM information_schema.tables WHERE table_schema = 'keqa'")}


@pytest.fixture(scope="module")
def upgrade_url(db_url):
    return fresh_database(db_url, "keqa_upgrade")


def test_upgrade_from_step_1_keeps_every_row_and_rolls_back(upgrade_url):
    assert migrate.migrate(upgrade_url, target=FIRST) == [FIRST]
    with psycopg.connect(upgrade_url) as conn:
        assert extension_version(conn) == "1.0"
        assert not has_function(conn, "keqa.box_near(cube, cube, double precision)")
        importer.import_graph(conn, sources=("aloof",), progress=False)
        conn.commit()
        before = fingerprint(conn)
        assert before["kg_edges"][0] > 30_000 and before["object_categories"][0] == 118

    applied = migrate.migrate(upgrade_url)
    assert applied == migrate.steps()[1:]
    with psycopg.connect(upgrade_url) as conn:
        assert extension_version(conn) == extension.default_version()
        assert has_function(conn, "keqa.box_near(cube, cube, double precision)")
        assert fingerprint(conn) == before
        assert conn.execute("SELECT keqa.categories_with_knowledge('UsedFor', '/c/en/cut_food')").fetchall() \
            == [("Knife",)]
        # Scene data in the new tables, with a ground-truth relation computed by the extension's predicates.
        conn.execute("INSERT INTO keqa.scene_layouts VALUES ('FloorPlan1', 1, 'kitchen', 'train')")
        conn.execute("INSERT INTO keqa.scene_rooms (room_id, layout_id, variant) VALUES ('FloorPlan1_v0', 'FloorPlan1', 0)")
        conn.execute("""
            INSERT INTO keqa.scene_objects (room_id, object_id, category, box, position, rotation)
            VALUES ('FloorPlan1_v0', 'Apple|1', 'Apple', cube(ARRAY[0.5, 0.9, 0.2], ARRAY[0.58, 0.98, 0.28]),
                    ARRAY[0.54, 0.94, 0.24], ARRAY[0, 0, 0]),
                   ('FloorPlan1_v0', 'CounterTop|1', 'CounterTop', cube(ARRAY[0, 0, 0], ARRAY[2, 0.9, 0.6]),
                    ARRAY[1, 0.45, 0.3], ARRAY[0, 0, 0])""")
        conn.execute("""
            INSERT INTO keqa.scene_relations
            SELECT a.room_id, a.object_id, 'on', b.object_id FROM keqa.scene_objects a JOIN keqa.scene_objects b
                ON a.room_id = b.room_id AND a.object_id <> b.object_id AND keqa.box_supported_by(a.box, b.box)""")
        assert conn.execute("SELECT subject_id, object_id FROM keqa.scene_relations").fetchall() == \
            [("Apple|1", "CounterTop|1")]
        conn.commit()

    rolled = migrate.rollback(upgrade_url, to=FIRST)
    assert rolled == list(reversed(migrate.steps()[1:]))
    with psycopg.connect(upgrade_url) as conn:
        assert extension_version(conn) == "1.0"
        assert "scene_objects" not in keqa_tables(conn)
        assert fingerprint(conn) == before

    assert migrate.migrate(upgrade_url) == migrate.steps()[1:]
    assert migrate.migrate(upgrade_url) == []  # safe to run twice
    with psycopg.connect(upgrade_url) as conn:
        assert fingerprint(conn) == before
        assert [s.applied for s in migrate.status(upgrade_url)] == [True] * len(migrate.steps())


def test_fresh_install_equals_upgrade_path(upgrade_url):
    """Every version installed fresh has the same functions as the oldest one upgraded to it, and
    each upgrade's way back removes what it added."""
    migrate.migrate(upgrade_url)
    query = """
        SELECT p.proname, pg_get_function_identity_arguments(p.oid), pg_get_functiondef(p.oid)
          FROM pg_proc p JOIN pg_depend d ON d.classid = 'pg_proc'::regclass AND d.objid = p.oid AND d.deptype = 'e'
          JOIN pg_extension e ON e.oid = d.refobjid WHERE e.extname = 'keqa' ORDER BY 1, 2"""
    versions = extension.versions()
    assert versions[0] == "1.0" and versions[-1] == extension.default_version()
    # migration 0016's view reads an extension function (the occupancy rule): off while the extension is
    # dropped and made again here
    migrate.rollback(upgrade_url, to="0015_exploring_agent")
    with psycopg.connect(upgrade_url, autocommit=True) as conn:
        upgraded = {}
        conn.execute("DROP EXTENSION keqa")
        conn.execute("CREATE EXTENSION keqa VERSION '1.0'")
        for version in versions:
            conn.execute(f"ALTER EXTENSION keqa UPDATE TO '{version}'")
            upgraded[version] = conn.execute(query).fetchall()
        for version in versions:
            conn.execute("DROP EXTENSION keqa")
            conn.execute(f"CREATE EXTENSION keqa VERSION '{version}'")
            assert conn.execute(query).fetchall() == upgraded[version], version
        for older in reversed(versions[:-1]):
            conn.execute(f"ALTER EXTENSION keqa UPDATE TO '{older}'")
            assert conn.execute(query).fetchall() == upgraded[older], older
        assert not has_function(conn, "keqa.point_in(cube, cube)")
        conn.execute("ALTER EXTENSION keqa UPDATE")
        assert extension_version(conn) == extension.default_version()
    migrate.migrate(upgrade_url)


def test_rollback_everything_then_nothing_left(upgrade_url):
    migrate.migrate(upgrade_url)
    assert migrate.rollback(upgrade_url, everything=True) == list(reversed(migrate.steps()))
    with psycopg.connect(upgrade_url) as conn:
        assert conn.execute("SELECT to_regnamespace('keqa')").fetchone()[0] is None
        assert extension_version(conn) is None
    assert migrate.rollback(upgrade_url) == []  # nothing to roll back is not an error
    assert migrate.migrate(upgrade_url) == migrate.steps()


def test_unknown_step_is_a_clear_error(db_url):
    from keqa.errors import KeqaError

    with pytest.raises(KeqaError, match="no migration step 'nope'"):
        migrate.migrate(db_url, target="nope")


def test_curated_graph_step_upgrades_and_rolls_back_with_data(upgrade_url):
    """A database with a knowledge graph at 0012 gets the review on `keqa db migrate` to 0013;
    rolled back, the look-ups read ConceptNet again and the graph is whole."""
    import os
    import subprocess

    from conftest import KEQA

    migrate.rollback(upgrade_url, everything=True)
    migrate.migrate(upgrade_url, target="0012_memory_segments")
    with psycopg.connect(upgrade_url) as conn:
        importer.import_graph(conn, sources=("aloof", "cn100k"), progress=False)
        conn.commit()
        before = fingerprint(conn)
    env = dict(os.environ, KEQA_DATABASE_URL=upgrade_url)
    done = subprocess.run([*KEQA, "db", "migrate", "--to", "0013_curated_knowledge"], env=env,
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert "loaded the curated knowledge graph" in done.stdout
    with psycopg.connect(upgrade_url) as conn:
        assert extension_version(conn) == "1.3"
        assert conn.execute("SELECT keqa.curated_categories('UsedFor', 'cut food')").fetchall() == \
            [("ButterKnife",), ("Knife",)]
        assert fingerprint(conn) == before
    migrate.rollback(upgrade_url, to="0012_memory_segments")
    with psycopg.connect(upgrade_url) as conn:
        assert extension_version(conn) == "1.2"
        assert "kg_curated_clauses" not in keqa_tables(conn)
        assert fingerprint(conn) == before
        assert not has_function(conn, "keqa.curated_categories(text, text)")
    migrate.migrate(upgrade_url)


def test_a_command_on_a_database_behind_the_code_says_to_migrate(upgrade_url):
    """A keqa upgraded over a database not yet migrated: the command that needs a newer step fails
    with one line and the hint to migrate, not only "function ... does not exist"."""
    import os
    import subprocess

    from conftest import KEQA

    migrate.migrate(upgrade_url, target="0017_keqa_extension_1_5")
    migrate.rollback(upgrade_url, to="0017_keqa_extension_1_5")     # where the module's tests left it later
    done = subprocess.run([*KEQA, "memory", "list"], capture_output=True, text=True,
                          env={**os.environ, "KEQA_DATABASE_URL": upgrade_url})
    assert done.returncode == 1 and "Traceback" not in done.stderr, done.stderr
    names = migrate.steps()
    behind = len(names) - names.index("0017_keqa_extension_1_5") - 1
    said = f"({behind} migration step{'s' if behind > 1 else ''} not applied, from 0018_memory_run_claims): "
    assert "does not exist" in done.stderr and said + "run keqa db migrate" in done.stderr, done.stderr
    migrate.migrate(upgrade_url)
