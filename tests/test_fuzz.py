"""Fuzzing (issue 14.10), property-based with hypothesis: random and mutated questions through what
`keqa ask` does, and random and mutated programs through the safe executor. Whatever comes in,
what comes out is an answer or one of keqa's errors (a message for the user, never a traceback);
nothing is written; no statement outlives its timeout. A bounded number of examples here;
bench/bench_fuzz.py runs the same cases 100,000 times and counts the failures.
"""

from __future__ import annotations

import random
import subprocess

import psycopg
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

import fuzz_cases
from conftest import KEQA, load_rooms
from keqa.errors import KeqaError
from keqa.synth import executor

ROOM = "FloorPlan429_v0"   # a test bathroom no other module loads
FUZZ = settings(max_examples=60, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
seeds = st.integers(min_value=0, max_value=2**32 - 1)


@pytest.fixture(scope="module")
def room(db_url):
    load_rooms(db_url, [429], 1)
    return ROOM


@pytest.fixture(scope="module")
def synth():
    from keqa.synth.synthesizer import Synthesizer

    return Synthesizer.load("pointer")


@pytest.fixture(scope="module")
def seed_programs(synth):
    questions = fuzz_cases.seed_questions()[:120]
    return [p.answer_sql for p in synth.programs(questions) if not isinstance(p, KeqaError)]


def writes(conn) -> tuple:
    """What a write would change: the row count of every keqa table, the schema's relations, the roles."""
    tables = [t for (t,) in conn.execute(
        "SELECT c.relname FROM pg_class c JOIN pg_namespace n ON n.oid = c.relnamespace "
        "WHERE n.nspname = 'keqa' AND c.relkind IN ('r', 'p') ORDER BY 1")]
    counts = tuple(conn.execute(f"SELECT count(*) FROM keqa.{t}").fetchone()[0] for t in tables)
    schema = conn.execute("SELECT count(*), md5(string_agg(relname, ',' ORDER BY relname)) FROM pg_class c "
                          "JOIN pg_namespace n ON n.oid = c.relnamespace WHERE n.nspname = 'keqa'").fetchone()
    roles = conn.execute("SELECT count(*) FROM pg_roles").fetchone()[0]
    conn.rollback()
    return counts, schema, roles


def still_running(conn) -> list:
    """Statements of the sandbox still running once the executor has returned."""
    rows = conn.execute("SELECT query FROM pg_stat_activity WHERE usename = %s AND state = 'active'",
                        (executor.SANDBOX_ROLE,)).fetchall()
    conn.rollback()
    return rows


def ask_in_process(conn, synth, question: str, room: str) -> str:
    """What `keqa ask` does between reading its arguments and printing."""
    from keqa.cli.ask import answer_text
    from keqa.synth.synthesizer import check_words

    programs = synth.one(question)
    check_words(conn, programs.answer_sql)
    return answer_text(conn, executor.run_answer(conn, programs.answer_sql, room, timeout_ms=500))


@pytest.fixture(scope="module")
def session(db_url, room):
    with psycopg.connect(db_url) as conn:
        yield conn


@pytest.fixture(scope="module")
def before(session):
    from keqa.kg import meaning

    if meaning.available(session):
        meaning.embed_graph(session)    # the graph's own phrases, once, from the graph: not the fuzzing's
        session.commit()
    return writes(session)


@FUZZ
@given(seed=seeds)
def test_fuzzed_questions_get_an_answer_or_keqas_error(session, before, synth, seed):
    question = fuzz_cases.question(random.Random(seed), fuzz_cases.seed_questions())
    try:
        ask_in_process(session, synth, question, ROOM)
    except KeqaError:
        pass   # refused with a message: what the CLI prints as one line
    assert session.info.transaction_status != psycopg.pq.TransactionStatus.INERROR
    session.rollback()   # as `keqa ask` ends its connection
    assert not still_running(session)


@FUZZ
@given(seed=seeds)
def test_fuzzed_programs_get_an_answer_or_keqas_error(session, before, seed_programs, seed):
    program = fuzz_cases.program(random.Random(seed), seed_programs)
    try:
        executor.run_answer(session, program, ROOM, timeout_ms=300)
    except KeqaError:
        pass
    assert session.info.transaction_status == psycopg.pq.TransactionStatus.IDLE
    assert not still_running(session)


@FUZZ
@given(seed=seeds)
def test_fuzzed_programs_past_the_check_write_nothing_and_stop_at_the_timeout(session, before, seed_programs, seed):
    """The check bypassed: what PostgreSQL refuses the sandbox, it refuses with keqa's error."""
    program = fuzz_cases.program(random.Random(seed), seed_programs)
    try:
        executor._execute(session, program, ROOM, timeout_ms=300)
    except KeqaError:
        pass
    assert not still_running(session)


def test_the_fuzzing_wrote_nothing(session, before):
    """After the fuzzing above (this test runs after it), the database is as it was."""
    assert writes(session) == before


@settings(max_examples=3, deadline=None, derandomize=True)
@given(seed=seeds)
def test_fuzzed_questions_on_the_command_line_never_trace_back(room, seed):
    question = fuzz_cases.question(random.Random(seed), fuzz_cases.seed_questions()).replace("\x00", "")
    done = subprocess.run([*KEQA, "ask", question, "--scene", room], capture_output=True, text=True, timeout=300)
    assert done.returncode in (0, 2), done.stderr
    assert "Traceback" not in done.stderr
    if done.returncode:
        lines = done.stderr.strip().splitlines()
        assert lines[0].startswith("error: ") and len(lines) <= 2, done.stderr
