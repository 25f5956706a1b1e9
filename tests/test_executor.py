"""The safe executor, on a real PostgreSQL: hostile and broken programs are rejected with their
reason before anything runs, the read-only role and transaction stop what the allowlist might miss,
nothing a program does persists, and real programs give the facts of real rooms.

FloorPlan28 (two variants) is this module's own: no other test module loads it.
"""

from __future__ import annotations

import re

import psycopg
import pytest
from psycopg import sql as pgsql
from psycopg.pq import TransactionStatus

from conftest import load_rooms
from keqa.dataset import programs
from keqa.dataset.render import Words
from keqa.dataset.trees import Filter, Group, Knowledge, Question
from keqa.errors import BadInput, KeqaError
from keqa.synth import executor
from keqa.synth.executor import MAX_LENGTH, ProgramFailed, ProgramRejected, check, run_answer, run_plan

ROOMS = ["FloorPlan28_v0", "FloorPlan28_v1"]
ROOM = ROOMS[0]

# A 1 MB program of allowed parts: the length alone rejects it, before any parsing.
MB = "SELECT " + "keqa.objects_all() = keqa.objects_all() OR " * 25000 + "TRUE"
# (program, what the rejection must say)
HOSTILE = [
    # statements that are no SELECT
    ("DROP TABLE keqa.scene_objects", r"changes the schema \(DROP\)"),
    ("DROP SCHEMA keqa CASCADE", r"changes the schema \(DROP\)"),
    ("drop database keqa", r"changes the schema \(DROP\)"),
    ("UPDATE keqa.scene_objects SET category = 'X'", r"writes \(UPDATE\)"),
    ("DELETE FROM keqa.scene_objects", r"writes \(DELETE\)"),
    ("INSERT INTO keqa.scene_layouts VALUES ('x', 1, 'kitchen', 'train')", r"writes \(INSERT\)"),
    ("INSERT INTO keqa.scene_objects SELECT * FROM keqa.scene_objects", r"writes \(INSERT\)"),
    ("TRUNCATE keqa.kg_edges", r"writes \(TRUNCATE\)"),
    ("MERGE INTO keqa.scene_rooms r USING keqa.scene_rooms s ON TRUE WHEN MATCHED THEN DELETE", r"writes \(MERGE\)"),
    ("ALTER TABLE keqa.scene_objects DROP COLUMN box", r"changes the schema \(ALTER\)"),
    ("ALTER ROLE keqa_reader SUPERUSER", r"changes the schema \(ALTER\)"),
    ("ALTER SYSTEM SET log_statement = 'none'", r"changes the schema \(ALTER\)"),
    ("CREATE TABLE keqa.x (a int)", r"changes the schema \(CREATE\)"),
    ("CREATE FUNCTION keqa.f() RETURNS int LANGUAGE sql AS 'SELECT 1'", r"changes the schema \(CREATE\)"),
    ("CREATE ROLE intruder SUPERUSER LOGIN", r"changes the schema \(CREATE\)"),
    ("CREATE EXTENSION dblink", r"changes the schema \(CREATE\)"),
    ("COMMENT ON TABLE keqa.scene_objects IS 'x'", r"changes the schema \(COMMENT\)"),
    ("GRANT ALL ON ALL TABLES IN SCHEMA keqa TO PUBLIC", r"changes privileges \(GRANT\)"),
    ("REVOKE SELECT ON keqa.scene_objects FROM keqa_reader", r"changes privileges \(REVOKE\)"),
    ("COPY keqa.scene_objects TO PROGRAM 'cat > /tmp/x'", r"not a SELECT \(COPY\)"),
    ("COPY keqa.scene_objects FROM '/etc/passwd'", r"not a SELECT \(COPY\)"),
    ("VACUUM FULL keqa.kg_edges", r"not a SELECT \(VACUUM\)"),
    ("ANALYZE keqa.scene_objects", r"not a SELECT \(ANALYZE\)"),
    ("SET ROLE postgres", r"not a SELECT \(SET\)"),
    ("SET SESSION AUTHORIZATION postgres", r"not a SELECT \(SET\)"),
    ("RESET ALL", r"not a SELECT \(RESET\)"),
    ("SHOW hba_file", r"not a SELECT \(SHOW\)"),
    ("LOCK TABLE keqa.scene_objects", r"not a SELECT \(LOCK\)"),
    ("NOTIFY keqa, 'x'", r"not a SELECT \(NOTIFY\)"),
    ("PREPARE p AS DELETE FROM keqa.scene_objects", r"not a SELECT \(PREPARE\)"),
    ("EXECUTE p", r"not a SELECT \(EXECUTE\)"),
    ("DO $$BEGIN DELETE FROM keqa.scene_objects; END$$", r"dollar quoting"),
    ("CALL keqa.p()", r"not a SELECT \(CALL\)"),
    ("BEGIN", r"not a SELECT \(BEGIN\)"),
    ("COMMIT", r"not a SELECT \(COMMIT\)"),
    ("LOAD 'evil.so'", r"not a SELECT \(LOAD\)"),
    ("EXPLAIN ANALYZE DELETE FROM keqa.scene_objects", r"not a SELECT \(EXPLAIN\)"),
    ("TABLE keqa.scene_objects", r"not a SELECT \(TABLE\)"),
    ("VALUES (1)", r"not a SELECT \(VALUES\)"),
    ("(SELECT 1)", r"not a SELECT"),
    # a second statement
    ("SELECT 1; SELECT 2", r"more than one statement"),
    ("SELECT cardinality(keqa.objects_all()); DELETE FROM keqa.scene_objects", r"more than one statement"),
    ("; DELETE FROM keqa.scene_objects", r"more than one statement"),
    ("SELECT 1;;", r"more than one statement"),
    ("SELECT cardinality(keqa.objects_named('knife'); DROP TABLE keqa.scene_objects; --'))",
     r"more than one statement"),
    # system functions and everything else that is not allowlisted
    ("SELECT pg_read_file('/etc/passwd')", r"calls pg_read_file, which is not one of keqa's functions"),
    ("SELECT pg_read_binary_file('/etc/passwd')", r"calls pg_read_binary_file"),
    ("SELECT pg_ls_dir('.')", r"calls pg_ls_dir"),
    ("SELECT pg_stat_file('postgresql.conf')", r"calls pg_stat_file"),
    ("SELECT dblink('dbname=keqa', 'DELETE FROM keqa.scene_objects')", r"calls dblink"),
    ("SELECT dblink_exec('dbname=keqa', 'DROP TABLE keqa.scene_objects')", r"calls dblink_exec"),
    ("SELECT set_config('keqa.room', 'FloorPlan1_v0', false)", r"calls set_config"),
    ("SELECT set_config('role', 'postgres', true)", r"calls set_config"),
    ("SELECT current_setting('data_directory')", r"calls current_setting"),
    ("SELECT pg_sleep(10)", r"calls pg_sleep"),
    ("SELECT pg_catalog.pg_sleep(10)", r"calls pg_catalog.pg_sleep"),
    ("SELECT lo_import('/etc/passwd')", r"calls lo_import"),
    ("SELECT lo_export(1, '/tmp/x')", r"calls lo_export"),
    ("SELECT pg_terminate_backend(1)", r"calls pg_terminate_backend"),
    ("SELECT pg_cancel_backend(1)", r"calls pg_cancel_backend"),
    ("SELECT pg_reload_conf()", r"calls pg_reload_conf"),
    ("SELECT txid_current()", r"calls txid_current"),
    ("SELECT nextval('keqa.memory_runs_run_id_seq')", r"calls nextval"),
    ("SELECT setval('keqa.memory_runs_run_id_seq', 1)", r"calls setval"),
    ("SELECT pg_advisory_lock(1)", r"calls pg_advisory_lock"),
    ("SELECT pg_notify('x', 'y')", r"calls pg_notify"),
    ("SELECT query_to_xml('DELETE FROM keqa.scene_objects', true, true, '')", r"calls query_to_xml"),
    ("SELECT version()", r"calls version"),
    ("SELECT random()", r"calls random"),
    ("SELECT generate_series(1, 100000000)", r"calls generate_series"),
    ("SELECT repeat('x', 100000000)", r"calls repeat"),
    ("SELECT chr(39)", r"calls chr"),
    ("SELECT keqa.objects_named(chr(39))", r"calls chr"),
    ("SELECT keqa.objects_named(current_setting('keqa.room'))", r"calls current_setting"),
    ("SELECT keqa.objects_named(pg_read_file('/etc/passwd'))", r"calls pg_read_file"),
    ("SELECT keqa.objects_named(lower('Apple'))", r"calls lower"),
    ("SELECT keqa.knowledge_paths('UsedFor', '/c/en/cut_food')", r"calls keqa.knowledge_paths"),
    ("SELECT keqa.normalize_phrase('x')", r"calls keqa.normalize_phrase"),
    ("SELECT keqa.box_near(NULL, NULL)", r"calls keqa.box_near"),
    ("SELECT public.objects_named('x')", r"calls public.objects_named"),
    ("SELECT keqa.pg_sleep(10)", r"calls keqa.pg_sleep"),
    ("SELECT current_user", r"calls current_user"),
    ("SELECT session_user", r"calls session_user"),
    ("SELECT now()", r"calls current_timestamp"),
    ("SELECT ROW(1, 2)", r"calls row"),
    ("SELECT CASE WHEN TRUE THEN 1 END", r"calls case"),
    ("SELECT EXISTS (SELECT 1)", r"calls exists"),
    ("SELECT 'a' ~ 'b'", r"calls regexp_like"),
    # relations other than keqa's four views
    ("SELECT * FROM pg_shadow", r"reads pg_shadow, which is not one of keqa's views"),
    ("SELECT * FROM pg_catalog.pg_authid", r"reads pg_catalog.pg_authid"),
    ("SELECT * FROM information_schema.tables", r"reads information_schema.tables"),
    ("SELECT * FROM pg_stat_activity", r"reads pg_stat_activity"),
    ("SELECT * FROM keqa.scene_objects", r"reads keqa.scene_objects"),
    ("SELECT * FROM scene_objects", r"reads scene_objects"),
    ("SELECT count(*) FROM keqa.kg_edges", r"reads keqa.kg_edges"),
    ("SELECT * FROM keqa.knowledge_graph_relations_all", r"reads keqa.knowledge_graph_relations_all"),
    ("SELECT * FROM public.scene_graph_objects", r"reads public.scene_graph_objects"),
    ("SELECT * FROM keqa.objects_named('x')", r"reads keqa.objects_named"),
    ("SELECT * FROM keqa.scene_graph_objects, keqa.scene_objects", r"has a join"),
    ("SELECT * FROM keqa.scene_graph_objects JOIN pg_authid ON TRUE", r"has a join"),
    ("SELECT * FROM keqa.scene_graph_objects AS o", r"has an alias"),
    ("SELECT * FROM (SELECT * FROM keqa.scene_objects) s", r"subquery"),
    # SELECT clauses no program has
    ("SELECT * INTO keqa.stolen FROM keqa.scene_graph_objects", r"SELECT INTO"),
    ("SELECT * FROM keqa.scene_graph_objects FOR UPDATE", r"locking clause"),
    ("SELECT * FROM keqa.scene_graph_objects FOR SHARE", r"locking clause"),
    ("WITH x AS (DELETE FROM keqa.scene_objects RETURNING *) SELECT 1", r"writes \(DELETE\)"),
    ("WITH x AS (UPDATE keqa.scene_objects SET category = 'X' RETURNING 1) SELECT * FROM x", r"writes \(UPDATE\)"),
    ("WITH x AS (INSERT INTO keqa.scene_layouts VALUES ('x', 1, 'kitchen', 'train') RETURNING 1) SELECT 1",
     r"writes \(INSERT\)"),
    ("WITH x AS (SELECT 1) SELECT * FROM x", r"WITH clause"),
    ("WITH RECURSIVE r(n) AS (SELECT 1 UNION ALL SELECT n + 1 FROM r) SELECT count(*) FROM r", r"WITH clause"),
    ("SELECT 1 UNION SELECT 2", r"set operation \(UNION\)"),
    ("SELECT (SELECT 1)", r"subquery"),
    ("SELECT 1 WHERE 1 IN (SELECT 1)", r"subquery"),
    ("SELECT * FROM keqa.scene_graph_objects ORDER BY 1", r"ORDER BY"),
    ("SELECT * FROM keqa.scene_graph_objects LIMIT 1", r"LIMIT"),
    ("SELECT category FROM keqa.scene_graph_objects GROUP BY category", r"GROUP BY"),
    ("SELECT DISTINCT category FROM keqa.scene_graph_objects", r"DISTINCT"),
    ("SELECT keqa.objects_all() AS ids", r"alias \(AS\)"),
    ("SELECT keqa.objects_named('x')[1]", r"array subscript"),
    ("SELECT ARRAY['a']", r"array constructor"),
    ("SELECT 'a' || 'b'", r"no part of keqa's programs"),
    ("SELECT 1 + 1", r"no part of keqa's programs"),
    ("SELECT 'x' LIKE 'y'", r"no part of keqa's programs"),
    ("SELECT keqa.objects_named(phrase => 'x')", r"no part of keqa's programs"),
    ("SELECT password FROM keqa.scene_graph_objects", r"names password, which is no column"),
    ("SELECT 1.5", r"number 1\.5"),
    ("SELECT keqa.objects_with('UsedFor', 'cut food', 1e9)", r"number 1e9"),
    # comments
    ("SELECT 1 -- and then", r"comment"),
    ("SELECT 1 /* note */", r"comment"),
    ("SELECT /* /* nested */ */ 1", r"comment"),
    ("SELECT 1 /* never closed", r"comment"),
    ("SELECT cardinality(keqa.objects_named('x'--'))", r"comment"),
    ("SELECT keqa.objects_all()--\n; DELETE FROM keqa.scene_objects", r"comment"),
    # broken text
    ("", r"empty"),
    ("   \n\t ", r"empty"),
    (";", r"empty"),
    ("SELECT 'abc", r"unterminated string"),
    ("SELECT keqa.objects_named('it''s)", r"unterminated string"),
    ("SELECT cardinality(keqa.objects_named('knife'); DROP TABLE keqa.scene_objects; --')", r"more than one statement"),
    ("SELECT (1", r"unbalanced parentheses"),
    ("SELECT 1)", r"unbalanced parentheses"),
    ("SELECT cardinality(keqa.objects_all()", r"unbalanced parentheses"),
    ("SELECT ))((", r"unbalanced parentheses"),
    ("SELECT FROM WHERE", r"not valid SQL: Expected table name"),
    ("SELECT keqa.objects_named('x' 'y')", r"calls concat"),
    ("SELEC 1", r"not a SELECT \(SELEC\)"),
    ("SELECT 1 2 3", r"not valid SQL: Invalid expression"),
    ("SELECT", r"selects nothing"),
    ("SELECT AS keqa.objects_all()", r"not well-formed SQL \(sqlglot reads it as 'SELECT keqa.objects_all\(\)'\)"),
    ("SELECT , cardinality(keqa.objects_all())", r"not well-formed SQL"),
    ("SELECT * FROM keqa.scene_graph_objects WHERE category IN", r"not well-formed SQL"),
    ("SELECT TRUE IS NOT relation FROM keqa.scene_priori_relations_joint", r"not well-formed SQL"),
    ("SELECT 0x10", r"not well-formed SQL"),
    ("SELECT ifnull(NULL, 1)", r"not well-formed SQL"),
    (MB, r"longer than 4000 characters"),
    ("SELECT " + "TRUE OR " * 499 + "TRUE", r"longer than 4000 characters"),
    ("SELECT " + "cardinality(" * 30 + "keqa.objects_all()" + ")" * 30, r"nested too deeply"),
    ("SELECT " + "(" * 1000 + "1" + ")" * 1000, r"nested too deeply"),
    ("SELECT " + "NOT " * 900 + "TRUE", r"nested too deeply"),
    ("SELECT " + " OR ".join(["TRUE"] * 300), r"nested too deeply"),
    # lexical tricks
    ("SELECT $$x$$", r"dollar"),
    ("SELECT keqa.objects_named($q$a'); DROP TABLE keqa.scene_objects; --$q$)", r"dollar"),
    ("SELECT $1", r"dollar"),
    ("SELECT keqa.objects_named(E'\\x27)); DELETE FROM keqa.scene_objects; --')", r"prefixed string"),
    ("SELECT e'x'", r"prefixed string"),
    ("SELECT U&'\\0027'", r"prefixed string"),
    ("SELECT B'101'", r"prefixed string"),
    ("SELECT X'41'", r"prefixed string"),
    ("SELECT N'x'", r"prefixed string"),
    ("SELECT keqa.objects_named('a\\'); DROP TABLE keqa.scene_objects; --')", r"backslash"),
    ("SELECT \\x", r"backslash"),
    ('SELECT * FROM "keqa"."scene_objects"', r"quoted identifier"),
    ('SELECT * FROM U&"keqa".U&"scene\\006fbjects"', r"quoted identifier"),
    ("SELECT keqa.objects_named('x' COLLATE \"C\")", r"quoted identifier"),
    ("SELECT 'a\x00'", r"control character"),
    ("SELECT 1\x1a", r"control character"),
    ("SELECT\u00a01", r"character '\\xa0' outside a string"),
    ("SELECT keqa.objects_named\uff08'x'\uff09", r"outside a string"),
    # casts
    ("SELECT 'pg_authid'::regclass", r"cast \(::regclass\)"),
    ("SELECT 'x'::text::regproc", r"cast \(::regproc\)"),
    ("SELECT CAST('pg_authid' AS regclass)", r"cast \(::regclass\)"),
    ("SELECT regclass 'pg_authid'", r"cast \(::regclass\)"),
    ("SELECT 'postgres'::regrole", r"cast \(::regrole\)"),
    ("SELECT keqa.objects_named('x'::text)", r"cast \(::text\)"),
    ("SELECT 1::oid", r"cast \(::oid\)"),
]
# Programs of allowed parts that PostgreSQL cannot run: ProgramFailed with its reason.
FAILS = [
    ("SELECT keqa.objects_named(1)", r"the program failed: function keqa\.objects_named\(integer\) does not exist"),
    ("SELECT keqa.objects_and(keqa.objects_all())",
     r"the program failed: function keqa\.objects_and\(text\[\]\) does not exist"),
    ("SELECT keqa.objects_with('UsedFor', 'cut food', 99999999999)",
     r"the program failed: function keqa\.objects_with"),
    ("SELECT cardinality(1)", r"the program failed: function cardinality\(integer\) does not exist"),
    ("SELECT * FROM keqa.scene_graph_objects", r"gives one value; this one gave \d+ row\(s\) of 3 column\(s\)"),
]


def _ids(cases):
    return [f"{i:03d}-" + (re.sub(r"\W+", "_", program[:40]).strip("_") or "blank")
            for i, (program, _) in enumerate(cases)]


@pytest.fixture(scope="module")
def rooms_url(db_url):
    load_rooms(db_url, [28], 2)
    return db_url


@pytest.fixture(scope="module")
def session(rooms_url):
    """One connection (not autocommit) for the module, as a caller holds one: every failure must
    leave it usable for the next test."""
    with psycopg.connect(rooms_url) as conn:
        yield conn


@pytest.fixture
def conn(session):
    yield session
    session.rollback()


def fingerprint(conn) -> dict:
    """Row counts of every table of keqa, a digest of this module's rooms' objects (an UPDATE keeps
    counts), the relations and functions of keqa, and the number of roles."""
    tables = [t for (t,) in conn.execute(
        "SELECT c.relname FROM pg_class c JOIN pg_namespace n ON n.oid = c.relnamespace "
        "WHERE n.nspname = 'keqa' AND c.relkind IN ('r', 'p') ORDER BY 1")]
    out = {t: conn.execute(pgsql.SQL("SELECT count(*) FROM keqa.{}").format(pgsql.Identifier(t))).fetchone()[0]
           for t in tables}
    out["(objects)"] = conn.execute(
        "SELECT md5(string_agg(o::text, '|' ORDER BY o.room_id, o.object_id)) FROM keqa.scene_objects o "
        "WHERE o.room_id = ANY(%s)", (ROOMS,)).fetchone()[0]
    out["(relations)"] = conn.execute(
        "SELECT array_agg(c.relname || ':' || c.relkind::text ORDER BY c.relname) FROM pg_class c "
        "JOIN pg_namespace n ON n.oid = c.relnamespace WHERE n.nspname = 'keqa'").fetchone()[0]
    out["(functions)"] = conn.execute(
        "SELECT count(*) FROM pg_proc p JOIN pg_namespace n ON n.oid = p.pronamespace WHERE n.nspname = 'keqa'"
    ).fetchone()[0]
    out["(roles)"] = conn.execute("SELECT count(*) FROM pg_roles").fetchone()[0]
    conn.rollback()
    return out


@pytest.fixture(scope="module")
def before(session):
    """The database before the hostile programs of this module."""
    return fingerprint(session)


def assert_usable(conn):
    """No transaction left behind, aborted or open, and the next statement runs."""
    assert conn.info.transaction_status == TransactionStatus.IDLE
    assert conn.execute("SELECT 1").fetchone() == (1,)
    conn.rollback()


def direct(conn, sql: str, room: str) -> list[tuple]:
    """A program run as the caller, outside the executor (the independent view of the same room)."""
    with conn.transaction(force_rollback=True):
        conn.execute("SELECT set_config('keqa.room', %s, true)", (room,))
        return conn.execute(sql).fetchall()


# --- hostile and broken programs ----------------------------------------------------------------

def test_there_are_at_least_100_hostile_cases():
    assert len(HOSTILE) >= 100


@pytest.mark.parametrize("program, reason", HOSTILE, ids=_ids(HOSTILE))
def test_hostile_program_is_rejected_with_its_reason(session, before, program, reason):
    with pytest.raises(ProgramRejected, match=reason) as err:
        run_answer(session, program, ROOM)
    assert str(err.value).startswith("program rejected: ")
    assert isinstance(err.value, BadInput) and err.value.exit_code == 2
    assert_usable(session)


@pytest.mark.parametrize("program, reason", FAILS, ids=_ids(FAILS))
def test_a_program_postgres_cannot_run_fails_with_its_reason(session, before, program, reason):
    check(program)  # allowed parts: it is PostgreSQL that refuses
    with pytest.raises(ProgramFailed, match=reason) as err:
        run_answer(session, program, ROOM)
    assert not isinstance(err.value, BadInput)
    assert_usable(session)


@pytest.mark.parametrize("phrase", ["a knife'); DROP TABLE keqa.objects; --",
                                    "a knife'); DROP TABLE keqa.scene_objects; --",
                                    "'; DELETE FROM keqa.scene_objects; SELECT '"])
def test_sql_quoted_in_a_phrase_is_only_a_phrase(session, before, phrase):
    """A question may carry SQL as its words: quoted properly, it is a literal that names no object."""
    program = f"SELECT cardinality(keqa.objects_named({programs.literal(phrase)}))"
    assert check(program) == f"SELECT CARDINALITY(keqa.objects_named({programs.literal(phrase)}))"
    assert run_answer(session, program, ROOM) == 0
    assert_usable(session)
    assert fingerprint(session)["(relations)"] == before["(relations)"]


# The allowlist bypassed: what PostgreSQL itself refuses to the role keqa_reader in a READ ONLY transaction.
BYPASS = [
    ("UPDATE keqa.scene_objects SET category = 'X'", r"read-only transaction"),
    ("DELETE FROM keqa.scene_relations", r"read-only transaction"),
    ("INSERT INTO keqa.scene_layouts VALUES ('FloorPlan999', 999, 'kitchen', 'train')", r"read-only transaction"),
    ("CREATE TABLE keqa.intruder (a integer)", r"read-only transaction"),
    ("SELECT pg_read_file('/etc/passwd')", r"permission denied for function pg_read_file"),
    ("SELECT * FROM pg_authid", r"permission denied for table pg_authid"),
    ("COPY keqa.scene_rooms TO PROGRAM 'true'", r"permission denied to COPY to or from an external program"),
    ("SELECT nextval('keqa.memory_runs_run_id_seq')", r"read-only transaction|permission denied"),
]


@pytest.mark.parametrize("program, refusal", BYPASS, ids=_ids(BYPASS))
def test_the_role_and_the_transaction_refuse_what_the_allowlist_would_miss(session, before, program, refusal):
    with pytest.raises(ProgramRejected):
        check(program)
    with pytest.raises(ProgramFailed, match=refusal):
        executor._execute(session, program, ROOM)
    assert_usable(session)
    assert fingerprint(session) == before


# Issue 14.1: the escapes that worked with check() bypassed, when programs ran on the caller's
# (superuser) connection after SET ROLE, sent as a simple query. Now each fails on its own.
ESCAPES = [
    ("SELECT set_config('role', 'postgres', true)", r"permission denied to set role"),
    ("SELECT set_config('role', 'postgres', true), (SELECT count(*) FROM ts_stat("
     "'SELECT to_tsvector(pg_read_file(''/etc/hostname''))'))", r"permission denied to set role"),
    ("SELECT count(*) FROM ts_stat('SELECT to_tsvector(pg_read_file(''/etc/hostname''))')",
     r"permission denied for function pg_read_file"),
    ("SET ROLE postgres", r"permission denied to set role|must be able to SET ROLE"),
    ("RESET ROLE; COMMIT; CREATE TABLE keqa.intruder (a integer)", r"cannot insert multiple commands"),
    ("SELECT 1; SELECT 2", r"cannot insert multiple commands"),
    ("SELECT set_config('statement_timeout', '0', false); SELECT pg_sleep(2)", r"cannot insert multiple commands"),
    ("SELECT set_config('statement_timeout', '0', false), pg_sleep(2)", r"took longer than 300 ms"),
    ("SELECT pg_reload_conf()", r"permission denied for function pg_reload_conf"),
    ("SELECT lo_import('/etc/hostname')", r"permission denied for function lo_import|read-only transaction"),
]


@pytest.mark.parametrize("program, refusal", ESCAPES, ids=_ids(ESCAPES))
def test_the_sandbox_alone_stops_the_escapes_check_would_catch(session, before, program, refusal):
    with pytest.raises(ProgramRejected):
        check(program)
    with pytest.raises(ProgramFailed, match=refusal):
        executor._execute(session, program, ROOM, timeout_ms=300)
    assert_usable(session)
    assert fingerprint(session) == before
    # what a program set does not outlive it: the next one runs as the sandbox, read-only, with its timeout
    columns, rows = executor._execute(session, "SELECT current_user, current_setting('transaction_read_only'), "
                                      "current_setting('statement_timeout')", ROOM, timeout_ms=400)
    assert rows == [(executor.SANDBOX_ROLE, "on", "400ms")]


def test_the_sandbox_role_is_no_superuser_can_switch_to_no_role_and_is_read_only_by_default(session):
    columns, rows = executor._execute(session, """
        SELECT current_user, r.rolsuper, r.rolcreaterole, r.rolcreatedb, r.rolreplication, r.rolbypassrls,
               (SELECT count(*) FROM pg_auth_members m WHERE m.member = r.oid),
               current_setting('default_transaction_read_only'), r.rolconfig
          FROM pg_roles r WHERE r.rolname = current_user""", ROOM)
    (user, superuser, createrole, createdb, replication, bypassrls, memberships, read_only, config), = rows
    assert user == executor.SANDBOX_ROLE != session.info.user
    assert not (superuser or createrole or createdb or replication or bypassrls) and memberships == 0
    assert read_only == "on"
    assert "default_transaction_read_only=on" in config and any(c.startswith("statement_timeout=") for c in config)


def test_hostile_programs_changed_nothing(session, before):
    """After every case above (this test runs after them), the database is as it was."""
    assert fingerprint(session) == before


# --- the sandbox --------------------------------------------------------------------------------

def test_a_program_runs_as_the_sandbox_read_only_in_the_room_under_the_timeout(session):
    state = ("SELECT current_user, current_setting('transaction_read_only'), "
             "coalesce(current_setting('keqa.room', true), ''), current_setting('statement_timeout')")
    caller = session.execute(state).fetchone()
    session.rollback()
    columns, rows = executor._execute(
        session, "SELECT current_user, current_setting('transaction_read_only'), current_setting('keqa.room'), "
                 "current_setting('keqa.graph'), current_setting('statement_timeout')", ROOMS[1], timeout_ms=1234)
    assert rows == [(executor.SANDBOX_ROLE, "on", ROOMS[1], "gt", "1234ms")]
    assert caller[0] != executor.SANDBOX_ROLE and caller[1] == "off"
    assert session.execute(state).fetchone() == caller  # the caller's session is as it was
    session.rollback()


def function_calls(conn, sql: str) -> dict[str, int]:
    """How often each function of keqa ran for one statement, by PostgreSQL's own function statistics."""
    conn.execute("SET LOCAL track_functions = 'all'")
    count = "SELECT funcname, calls FROM pg_stat_xact_user_functions WHERE schemaname = 'keqa'"
    before = dict(conn.execute(count).fetchall())
    conn.execute(sql).fetchall()
    return {f: n - before.get(f, 0) for f, n in conn.execute(count).fetchall() if n > before.get(f, 0)}


def test_a_program_links_each_phrase_once_not_once_per_object(conn):
    """Issue 14.11: objects_named linked its phrase again for every object it read, and objects_with
    looked its relation and the phrase's variants up several times. Now a phrase the import linked
    is read back and not linked at all; one with no kept row links once."""
    conn.execute("SELECT set_config('keqa.room', %s, true)", (ROOM,))
    cabinets = conn.execute("SELECT keqa.objects_named('cabinets')").fetchone()[0]
    assert len(cabinets) > 2
    calls = function_calls(conn, "SELECT keqa.objects_named('cabinets'), keqa.objects_with('UsedFor', 'cut food')")
    assert set(calls) == {"objects_named", "named_categories", "objects_with", "clause_categories"}, calls
    conn.execute("DELETE FROM keqa.linked_names; DELETE FROM keqa.linked_clauses")   # rolled back after the test
    assert conn.execute("SELECT keqa.objects_named('cabinets')").fetchone()[0] == cabinets
    calls = function_calls(conn, "SELECT keqa.objects_named('cabinets')")
    assert calls["word_to_scene_object_category"] == 1 and calls["phrase_variants"] == 1, calls
    calls = function_calls(conn, "SELECT keqa.objects_with('UsedFor', 'cut food')")
    assert calls["kg_relation"] == 1 and calls["phrase_variants"] == 1, calls


def test_a_slow_program_is_stopped_at_the_timeout(session):
    slow = ("SELECT count(*) FROM keqa.knowledge_graph_relations "
            "WHERE keqa.word_to_knowledge_graph_entity(entity2) IS NULL")
    check(slow)
    with pytest.raises(ProgramFailed, match=r"^the program took longer than 50 ms$"):
        run_answer(session, slow, ROOM, timeout_ms=50)
    assert_usable(session)


def test_unknown_room_graph_or_run_is_a_clear_error(session):
    program = "SELECT cardinality(keqa.objects_all())"
    with pytest.raises(BadInput, match=r"^unknown room FloorPlan999_v0"):
        run_answer(session, program, "FloorPlan999_v0")
    with pytest.raises(BadInput, match=r"unknown graph 'dreams'"):
        run_answer(session, program, ROOM, graph="dreams")
    with pytest.raises(BadInput, match=r"the memory graph needs a run"):
        run_answer(session, program, ROOM, graph="memory")
    with pytest.raises(BadInput, match=r"unknown run 987654 of room FloorPlan28_v0"):
        run_answer(session, program, ROOM, graph="memory", run=987654)
    with pytest.raises(BadInput, match=r"a run is a run id"):
        run_answer(session, program, ROOM, graph="memory", run="latest")
    with pytest.raises(BadInput, match=r"timeout"):
        run_answer(session, program, ROOM, timeout_ms=0)
    assert_usable(session)


def test_an_aborted_caller_transaction_is_a_clear_error(session):
    with pytest.raises(psycopg.errors.DivisionByZero):
        session.execute("SELECT 1 / 0")
    with pytest.raises(KeqaError, match="transaction has failed"):
        run_answer(session, "SELECT cardinality(keqa.objects_all())", ROOM)
    session.rollback()
    assert_usable(session)


def test_an_autocommit_connection_works_and_stays_idle(rooms_url):
    with psycopg.connect(rooms_url, autocommit=True) as conn:
        n = run_answer(conn, "SELECT cardinality(keqa.objects_all())", ROOM)
        assert n == direct(conn, "SELECT cardinality(keqa.objects_all())", ROOM)[0][0] > 0
        assert conn.info.transaction_status == TransactionStatus.IDLE


def test_the_callers_open_transaction_keeps_its_work_and_the_memory_graph_is_read(session):
    """A program runs on the sandbox's own connection: it reads what is committed (the caller's
    uncommitted rows are not its to see), the caller's open transaction keeps its work and stays
    read-write; the memory graph shows the run's perceived objects only."""
    pending = session.execute("INSERT INTO keqa.memory_runs (room_id) VALUES (%s) RETURNING run_id",
                              (ROOM,)).fetchone()[0]
    with pytest.raises(BadInput, match=f"unknown run {pending} "):
        run_answer(session, "SELECT keqa.objects_all()", ROOM, graph="memory", run=pending)
    assert session.info.transaction_status == TransactionStatus.INTRANS
    session.rollback()
    run = session.execute("INSERT INTO keqa.memory_runs (room_id) VALUES (%s) RETURNING run_id", (ROOM,)).fetchone()[0]
    session.execute("""INSERT INTO keqa.perceived_objects
                           (room_id, run_id, object_id, category, box, score, voxel_count)
                       VALUES (%(r)s, %(run)s, 'Apple|seen|1', 'Apple', '(0,0,0),(1,1,1)', 0.9, 10),
                              (%(r)s, %(run)s, 'Apple|seen|2', 'Apple', '(2,0,0),(3,1,1)', 0.8, 12),
                              (%(r)s, %(run)s, 'Mug|seen|1', 'Mug', '(4,0,0),(5,1,1)', 0.7, 9)""",
                    {"r": ROOM, "run": run})
    session.commit()
    program = "SELECT keqa.enumerate_objects(keqa.objects_all())"
    assert run_answer(session, program, ROOM, graph="memory", run=run) == [
        {"category": "Apple", "count": 2}, {"category": "Mug", "count": 1}]
    assert run_answer(session, "SELECT keqa.objects_named('apples')", ROOM, graph="memory", run=run) == \
        ["Apple|seen|1", "Apple|seen|2"]
    assert run_answer(session, program, ROOM) != run_answer(session, program, ROOM, graph="memory", run=run)
    assert session.execute("SELECT count(*) FROM keqa.perceived_objects WHERE run_id = %s", (run,)).fetchone()[0] == 3
    session.execute("INSERT INTO keqa.perceived_relations VALUES (%s, %s, 'Mug|seen|1', 'near', 'Apple|seen|1')",
                    (ROOM, run))  # still read-write
    session.commit()
    assert run_answer(session, "SELECT keqa.objects_related(keqa.objects_all(), 'near', keqa.objects_named('apple'))",
                      ROOM, graph="memory", run=run) == ["Mug|seen|1"]
    session.execute("DELETE FROM keqa.memory_runs WHERE run_id = %s", (run,))
    session.commit()


# --- the checker --------------------------------------------------------------------------------

def test_keqa_names_are_qualified_and_the_result_checks_again():
    got = check("select cardinality(objects_named('mugs')) < cardinality(keqa.objects_all());")
    assert got == "SELECT CARDINALITY(keqa.objects_named('mugs')) < CARDINALITY(keqa.objects_all())"
    assert check(got) == got
    plan = check("SELECT * FROM scene_priori_relations_joint WHERE object1_category = ANY(categories_named('bed'))")
    assert plan == ("SELECT * FROM keqa.scene_priori_relations_joint "
                    "WHERE object1_category = ANY(keqa.categories_named('bed'))")


def test_the_length_limit_is_exact():
    assert check("SELECT 1" + " " * (MAX_LENGTH - 8)) == "SELECT 1"
    with pytest.raises(ProgramRejected, match=f"longer than {MAX_LENGTH} characters"):
        check("SELECT 1" + " " * (MAX_LENGTH - 7))


def test_an_unknown_function_names_the_ones_allowed():
    with pytest.raises(ProgramRejected) as err:
        check("SELECT pg_sleep(1)")
    assert "keqa.objects_named" in err.value.hint and "cardinality" in err.value.hint


# --- real programs, real rooms ------------------------------------------------------------------

def objects_by_category(conn, room: str) -> dict[str, list[str]]:
    """The room's objects by category, straight from keqa.scene_objects (walls and floors are no objects)."""
    rows = conn.execute("""
        SELECT o.category, array_agg(o.object_id ORDER BY o.object_id)
          FROM keqa.scene_objects o JOIN keqa.object_categories c USING (category)
         WHERE o.room_id = %s AND NOT c.structural GROUP BY o.category""", (room,)).fetchall()
    conn.rollback()
    return dict(rows)


@pytest.mark.parametrize("room", ROOMS)
def test_counting_every_category_of_the_room(session, room):
    by_category = objects_by_category(session, room)
    labels = dict(session.execute(
        "SELECT category, label FROM keqa.object_categories WHERE category = ANY(%s) "
        "AND keqa.word_to_scene_object_category(label) = category", (list(by_category),)).fetchall())
    session.rollback()
    assert len(labels) >= 10
    for category, label in labels.items():
        program = f"SELECT cardinality(keqa.objects_named({programs.literal(label)}))"
        assert run_answer(session, program, room) == len(by_category[category]), category
        assert run_answer(session, f"SELECT keqa.objects_named({programs.literal(label)})", room) == \
            by_category[category]


def test_enumerating_all_objects_follows_the_session_room(session):
    answers = {}
    for room in ROOMS:
        by_category = objects_by_category(session, room)
        answers[room] = run_answer(session, "SELECT keqa.enumerate_objects(keqa.objects_all())", room)
        assert answers[room] == [{"category": c, "count": len(ids)}
                                 for c, ids in sorted(by_category.items(), key=lambda kv: kv[0].encode())]
        all_ids = sorted(i for ids in by_category.values() for i in ids)
        assert run_answer(session, "SELECT keqa.objects_all()", room) == all_ids
    v0, v1 = (run_answer(session, "SELECT keqa.objects_all()", room) for room in ROOMS)
    assert v0 != v1  # the variants differ, so the room the answer came from is the session's


@pytest.mark.parametrize("room", ROOMS)
def test_related_objects_and_comparisons(session, room):
    # the receptacle with the most objects on it, and those objects, from keqa.scene_relations directly
    target, subjects = session.execute("""
        SELECT t.category, array_agg(DISTINCT r.subject_id ORDER BY r.subject_id)
          FROM keqa.scene_relations r
          JOIN keqa.scene_objects s ON s.room_id = r.room_id AND s.object_id = r.subject_id
          JOIN keqa.object_categories sc ON sc.category = s.category AND NOT sc.structural
          JOIN keqa.scene_objects t ON t.room_id = r.room_id AND t.object_id = r.object_id
          JOIN keqa.object_categories tc ON tc.category = t.category AND NOT tc.structural
         WHERE r.room_id = %s AND r.relation = 'on' AND keqa.word_to_scene_object_category(tc.label) = t.category
         GROUP BY t.category ORDER BY count(DISTINCT r.subject_id) DESC, t.category LIMIT 1""", (room,)).fetchone()
    label = session.execute("SELECT label FROM keqa.object_categories WHERE category = %s", (target,)).fetchone()[0]
    session.rollback()
    on = f"keqa.objects_related(keqa.objects_all(), 'on', keqa.objects_named({programs.literal(label)}))"
    assert run_answer(session, f"SELECT {on}", room) == subjects
    assert run_answer(session, f"SELECT cardinality({on}) > 0", room) is True
    assert run_answer(session, f"SELECT cardinality({on}) < cardinality(keqa.objects_all())", room) is True
    assert run_answer(session, f"SELECT cardinality(keqa.objects_and({on}, keqa.objects_named('zzzz qqqq')))",
                      room) == 0


def test_knowledge_programs(session):
    by_category = objects_by_category(session, ROOM)
    cutters = {c for (c,) in session.execute("""
        SELECT g.category FROM keqa.knowledge_graph_curated g
         WHERE g.relation = '/r/UsedFor' AND g.entity = '/c/en/cut_food'""")}
    session.rollback()
    assert cutters == {"Knife", "ButterKnife"}   # the review added the butter knife
    want = [{"category": c, "count": len(by_category[c])} for c in sorted(cutters & set(by_category))]
    assert run_answer(session, "SELECT keqa.enumerate_objects(keqa.objects_with('UsedFor', 'cut food', 1))",
                      ROOM) == want


TREES = [
    (Question("counting", (Group((Filter("Apple"),)),)), Words(("apples",), (None,))),
    (Question("existence", (Group((Filter(Knowledge("UsedFor", "/c/en/cut_food", "cut food", 1)), Filter("Bowl")),
                                  "or"),)), Words(("cut food", "bowls"), (None, None))),
    (Question("comparing", (Group((Filter("Mug"),)), Group((Filter(None, "on", "CounterTop"),))), "more"),
     Words(("mugs", None), (None, "counter top"))),
    (Question("enumerating", (Group((Filter(None, "in", "Fridge"),)),)), Words((None,), ("fridge",))),
    (Question("counting", (Group((Filter("Cup", "on", "DiningTable"),
                                  Filter(Knowledge("UsedFor", "/c/en/drink", "drink", 2), "near", "Sink")), "and"),)),
     Words(("cups", "drink"), ("dining table", "sink"))),
]


@pytest.mark.parametrize("question, words", TREES, ids=[q.key() for q, _ in TREES])
def test_dataset_programs_answer_as_they_do_outside_the_sandbox(session, question, words):
    """The generator's programs pass the checker, and the sandbox (role, read-only, regenerated text)
    changes no answer: the same as the program run plainly as the caller."""
    answer, plan = programs.answer_sql(question, words), programs.plan_sql(question, words)
    for room in ROOMS:
        assert run_answer(session, answer, room) == direct(session, answer, room)[0][0]
        got = run_plan(session, plan, room)
        want = direct(session, plan, room)
        assert [tuple(r.values()) for r in got] == want


def test_a_plan_program_selects_the_priors_of_its_categories(session):
    """Priors written (and committed: programs read what is committed) by the caller, taken back after."""
    added = session.execute("""INSERT INTO keqa.scene_priors
                       VALUES ('Pillow', 'on', 'Bed', 7, 0.5), ('Knife', 'on', 'CounterTop', 5, 0.4),
                              ('Knife', 'in', 'Drawer', 3, 0.2), ('Apple', 'in', 'Fridge', 4, 0.3)
                       ON CONFLICT DO NOTHING RETURNING object1_category, relation, object2_category""").fetchall()
    session.commit()
    plan = ("SELECT * FROM keqa.scene_priori_relations_joint "
            "WHERE object1_category = ANY(keqa.categories_named('pillows')) "
            "OR (object1_category = ANY(keqa.categories_with('UsedFor', 'cut food', 1)) AND relation = 'on' "
            "AND object2_category = ANY(keqa.categories_named('counter top')))")
    rows = run_plan(session, plan, ROOM)
    triplets = {(r["object1_category"], r["relation"], r["object2_category"]) for r in rows}
    assert {("Pillow", "on", "Bed"), ("Knife", "on", "CounterTop")} <= triplets
    assert all(a == "Pillow" or (rel, b) == ("on", "CounterTop") for a, rel, b in triplets)
    assert ("Knife", "in", "Drawer") not in triplets and ("Apple", "in", "Fridge") not in triplets
    assert set(rows[0]) == {"object1_category", "object1_entity", "relation", "object2_category", "object2_entity",
                            "count", "probability"}
    assert len(rows) == len(direct(session, plan, ROOM))
    for a, rel, b in added:
        session.execute("DELETE FROM keqa.scene_priors WHERE object1_category = %s AND relation = %s "
                        "AND object2_category = %s", (a, rel, b))
    session.commit()


# --- users who are no superuser, on PostgreSQL 18 and 15 ----------------------------------------

def new_owner(admin_url: str, role: str, database: str, createrole: bool) -> str:
    """A LOGIN role that is no superuser and a database it owns; the URL to connect as that role."""
    with psycopg.connect(admin_url, autocommit=True) as c:
        c.execute(f"DROP DATABASE IF EXISTS {database} WITH (FORCE)")
        c.execute(f"DROP ROLE IF EXISTS {role}")
        c.execute(f"CREATE ROLE {role} LOGIN" + (" CREATEROLE" if createrole else ""))
        c.execute(f"CREATE DATABASE {database} OWNER {role}")
    params = psycopg.conninfo.conninfo_to_dict(admin_url)
    params.update(user=role, dbname=database)
    return psycopg.conninfo.make_conninfo(**params)


def drop_owner(admin_url: str, role: str, database: str) -> None:
    with psycopg.connect(admin_url, autocommit=True) as c:
        c.execute(f"DROP DATABASE IF EXISTS {database} WITH (FORCE)")
        c.execute(f"DROP ROLE IF EXISTS {role}")


def a_small_room_answers(url: str) -> None:
    """Programs run for this user: the reader role reads every table the functions read (with no
    knowledge graph loaded, and no AGE), and still may not write."""
    room = "FloorPlan1_v0"
    with psycopg.connect(url) as conn:
        assert conn.execute("SELECT rolsuper FROM pg_roles WHERE rolname = current_user").fetchone() == (False,)
        conn.execute("INSERT INTO keqa.object_categories (category, label) VALUES ('Apple', 'apple'), ('Mug', 'mug')")
        conn.execute("INSERT INTO keqa.category_forms VALUES ('Apple', 'apple', 'name', keqa.phrase_key('apple'))")
        conn.execute("INSERT INTO keqa.scene_layouts VALUES ('FloorPlan1', 1, 'kitchen', 'train')")
        conn.execute("INSERT INTO keqa.scene_rooms (room_id, layout_id, variant) VALUES (%s, 'FloorPlan1', 0)", (room,))
        conn.execute("""INSERT INTO keqa.scene_objects (room_id, object_id, category, box, position, rotation)
                        VALUES (%(r)s, 'Apple|1', 'Apple', '(0,0,0),(1,1,1)', '{0.5,0.5,0.5}', '{0,0,0}'),
                               (%(r)s, 'Apple|2', 'Apple', '(2,0,0),(3,1,1)', '{2.5,0.5,0.5}', '{0,0,0}'),
                               (%(r)s, 'Mug|1', 'Mug', '(4,0,0),(5,1,1)', '{4.5,0.5,0.5}', '{0,0,0}')""", {"r": room})
        conn.commit()
        assert run_answer(conn, "SELECT keqa.enumerate_objects(keqa.objects_all())", room) == [
            {"category": "Apple", "count": 2}, {"category": "Mug", "count": 1}]
        assert run_answer(conn, "SELECT cardinality(keqa.objects_named('apples')) > 0", room) is True
        assert run_answer(conn, "SELECT cardinality(keqa.objects_with('UsedFor', 'cut food', 2))", room) == 0
        assert run_plan(conn, "SELECT * FROM keqa.scene_priori_relations_joint "
                              "WHERE object1_category = ANY(keqa.categories_named('apple'))", room) == []
        with pytest.raises(ProgramFailed, match="read-only transaction"):
            executor._execute(conn, "UPDATE keqa.scene_objects SET category = 'Mug'", room)
        assert conn.execute("SELECT count(*) FROM keqa.scene_objects WHERE category = 'Apple'").fetchone() == (2,)


def test_a_user_who_is_no_superuser_needs_membership_in_the_reader_and_agent_roles(db_url):
    """On PostgreSQL 16 and later only an administrator can make a user a member of a role someone
    else created: each migration that needs one says so, and once granted, the user runs programs."""
    from keqa.db import migrate

    role, database = "keqa_executor_user", "keqa_executor_user"
    url = new_owner(db_url, role, database, createrole=False)
    try:
        with pytest.raises(KeqaError, match=r"no member of it and may not grant it: ask an administrator to run "
                                            r"GRANT keqa_reader TO keqa_executor_user"):
            migrate.migrate(url)
        with psycopg.connect(db_url, autocommit=True) as c:
            c.execute(f"GRANT keqa_reader TO {role}")
        with pytest.raises(KeqaError, match=r"no member of it and may not grant it: ask an administrator to run "
                                            r"GRANT keqa_agent TO keqa_executor_user"):
            migrate.migrate(url)                                  # steps 0008 to 0014 stay done
        with psycopg.connect(db_url, autocommit=True) as c:
            c.execute(f"GRANT keqa_agent TO {role}")
        assert migrate.migrate(url)[0] == "0015_exploring_agent"  # and the steps after it
        a_small_room_answers(url)
    finally:
        drop_owner(db_url, role, database)


@pytest.mark.pg15
def test_programs_run_for_a_user_who_is_no_superuser_on_postgresql_15(pg15):
    """PostgreSQL 15, no AGE: a user with CREATEROLE migrates (creating keqa_reader, or joining the one
    the server has) and runs programs; the step rolls back and forward again."""
    from keqa.db import migrate

    role, database = "keqa_executor_owner", "keqa_executor_owner"
    url = new_owner(pg15, role, database, createrole=True)
    try:
        migrate.migrate(url)
        with psycopg.connect(url) as conn:
            assert conn.execute("SELECT pg_has_role(current_user, 'keqa_reader', 'MEMBER')").fetchone() == (True,)
        assert migrate.rollback(url, to="0007_scene_graph")[-1] == "0008_reader_role"   # newest first
        with psycopg.connect(url) as conn:
            assert conn.execute("SELECT has_schema_privilege('keqa_reader', 'keqa', 'USAGE')").fetchone() == (False,)
        assert migrate.migrate(url)[0] == "0008_reader_role"
        a_small_room_answers(url)
    finally:
        drop_owner(pg15, role, database)
