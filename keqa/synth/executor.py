"""The safe executor: a generated program runs only if it has the shape keqa's programs have.

A model writes the programs, so each one is untrusted text. Four walls stand between it and the data:

1. a scan of the raw text: its length, and the lexical features where sqlglot's reading of a text
   and PostgreSQL's could differ or that could hide something (comments, dollar quotes,
   backslashes, prefixed strings E'…' U&'…', quoted identifiers, a second statement, deep nesting);
2. sqlglot's parse, then a walk over the whole tree that accepts only an allowlist of expression
   classes, each with an allowlist of its parts: one SELECT over keqa's four views, keqa's reasoning
   functions and four harmless builtins, comparisons, AND/OR/NOT, ANY/IN, IS, string and integer
   literals. Anything sqlglot parses that is not on the list is rejected, whatever it is;
3. what runs is the program as sqlglot regenerates it from the checked tree, so PostgreSQL reads
   exactly what was checked; and the regenerated text must have the program's own tokens (sqlglot
   reads some garbage leniently: "SELECT AS x" would become "SELECT x"). keqa's functions and views
   may be written without their schema; the regenerated program always says ``keqa.``;
4. it runs on a connection of its own that logs in as keqa_sandbox (migration 0014): no superuser,
   a member of no role it could switch to, READ ONLY by default, with its own statement timeout;
   sent in the extended protocol, so that the text is one statement; in a READ ONLY transaction with
   the statement timeout and the room set locally, always rolled back. That wall stands on its own:
   a program that got past the check still cannot switch role, read files, lift its timeout for
   another statement, or write (tests/test_executor.py, ESCAPES).
"""

from __future__ import annotations

import os
import re

import psycopg
import sqlglot
from psycopg.rows import tuple_row
from sqlglot import exp
from sqlglot.errors import SqlglotError
from sqlglot.tokens import TokenType

from keqa.errors import BadInput, DatabaseUnavailable, KeqaError

MAX_LENGTH = 4000
MAX_PARENTHESES = 20  # real programs nest 6 deep; sqlglot's parser recurses about 20 frames a level
MAX_DEPTH = 64        # tree levels: a plan program's ORs chain one level each
READER_ROLE = "keqa_reader"    # migration 0008: what the caller's connection once switched to
SANDBOX_ROLE = "keqa_sandbox"  # migration 0014: the login programs run as
SANDBOX_URL = "KEQA_SANDBOX_URL"            # where it must log in otherwise (a user's own server)
SANDBOX_PASSWORD = "KEQA_SANDBOX_PASSWORD"  # its password, on a server that asks for one

# The views programs read, with their columns (migrations 0001, 0004, 0007).
VIEWS = {
    "scene_priori_relations_joint": ("object1_category", "object1_entity", "relation", "object2_category",
                                     "object2_entity", "count", "probability"),
    "knowledge_graph_relations": ("entity1", "relation", "entity2", "weight"),
    "scene_graph_objects": ("object_id", "category", "box"),
    "scene_graph_relations": ("subject_id", "relation", "object_id"),
}
COLUMNS = frozenset(c for columns in VIEWS.values() for c in columns)

# The keqa extension's reasoning functions (sql/scene_graph.sql, linking.sql, knowledge.sql).
FUNCTIONS = frozenset({
    "objects_named", "objects_all", "objects_with", "objects_related", "objects_and", "objects_or",
    "enumerate_objects", "categories_named", "categories_with", "word_to_knowledge_graph_entity",
    "word_to_scene_object_category", "categories_with_knowledge", "category_has_knowledge",
})

# Every expression class a program may contain, with the parts (sqlglot args) it may have set.
# sqlglot reads cardinality(x) and array_length(x, n) as ArraySize.
_BINARY = frozenset({"this", "expression"})
_ALLOWED: dict[type, frozenset[str]] = {
    exp.Select: frozenset({"expressions", "from_", "where"}),
    exp.From: frozenset({"this"}),
    exp.Where: frozenset({"this"}),
    exp.Table: frozenset({"this", "db"}),
    exp.Column: frozenset({"this"}),
    exp.Identifier: frozenset({"this"}),     # quoted=True is not allowed (the scan rejects it first)
    exp.Dot: _BINARY,                        # keqa.<function>, checked below
    exp.Anonymous: frozenset({"this", "expressions"}),
    exp.ArraySize: _BINARY,
    exp.Count: frozenset({"this", "big_int"}),
    exp.Coalesce: frozenset({"this", "expressions"}),
    exp.Literal: frozenset({"this", "is_string"}),
    exp.Boolean: frozenset({"this"}),
    exp.Null: frozenset(),
    exp.Star: frozenset(),
    exp.Paren: frozenset({"this"}),
    exp.Not: frozenset({"this"}),
    exp.Neg: frozenset({"this"}),
    exp.Any: frozenset({"this"}),
    exp.In: frozenset({"this", "expressions"}),  # a list, never a subquery
    exp.Is: frozenset({"this", "expression", "negate"}),
    **{cls: _BINARY for cls in (exp.And, exp.Or, exp.EQ, exp.NEQ, exp.GT, exp.GTE, exp.LT, exp.LTE)},
}

# What a rejected part is called in the message.
_WORDS = {
    exp.Subquery: "a subquery", exp.Select: "a subquery", exp.Union: "a set operation (UNION)",
    exp.Intersect: "a set operation (INTERSECT)", exp.Except: "a set operation (EXCEPT)",
    exp.With: "a WITH clause", exp.CTE: "a WITH clause", exp.Into: "SELECT INTO",
    exp.Lock: "a locking clause (FOR UPDATE/SHARE)", exp.Join: "a join", exp.Alias: "an alias (AS)",
    exp.TableAlias: "an alias", exp.Distinct: "DISTINCT", exp.Group: "GROUP BY", exp.Having: "HAVING",
    exp.Order: "ORDER BY", exp.Limit: "LIMIT", exp.Offset: "OFFSET", exp.Bracket: "an array subscript",
    exp.Array: "an array constructor", exp.Placeholder: "a parameter", exp.Parameter: "a parameter",
}
_STATEMENTS = {**dict.fromkeys(("INSERT", "UPDATE", "DELETE", "MERGE", "TRUNCATE"), "writes"),
               **dict.fromkeys(("CREATE", "DROP", "ALTER", "COMMENT"), "changes the schema"),
               **dict.fromkeys(("GRANT", "REVOKE"), "changes privileges")}
_WRITES = (exp.DML, exp.TruncateTable, exp.Create, exp.Drop, exp.Alter, exp.Command)
_CONTROL = re.compile(r"[\x00-\x08\x0b\x0c\x0e-\x1f\x7f]")


class ProgramRejected(BadInput):
    """A program that is not one of the shapes keqa runs."""


class ProgramFailed(KeqaError):
    """A checked program that PostgreSQL could not finish."""


def _reject(reason: str, hint: str | None = None):
    raise ProgramRejected(f"program rejected: {reason}", hint=hint)


def _scan(sql: str) -> str:
    """The program without its trailing semicolon, if the raw text has nothing the parsers could
    read differently: a comment, a dollar quote, a backslash, a prefixed or unterminated string,
    a quoted identifier, a second statement, unbalanced or too deep parentheses."""
    if _CONTROL.search(sql):
        _reject("it has a control character")
    depth, i = 0, 0
    while i < len(sql):
        c = sql[i]
        if c == "'":
            if i and (sql[i - 1].isalnum() or sql[i - 1] in "_&"):
                _reject("it has a prefixed string (E'…', U&'…', B'…', X'…', N'…')")
            end = i + 1
            while (end := sql.find("'", end)) >= 0 and sql.startswith("''", end):
                end += 2
            if end < 0:
                _reject("it has an unterminated string literal")
            if "\\" in sql[i:end]:  # sqlglot reads \' as a quote; PostgreSQL does not
                _reject("it has a backslash")
            i = end + 1
            continue
        if sql.startswith(("--", "/*"), i):
            _reject("it has a comment")
        if c == "$":
            _reject("it has dollar quoting or a parameter ($)")
        if c == "\\":
            _reject("it has a backslash")
        if c == '"':
            _reject("it has a quoted identifier")
        if not c.isascii():
            _reject(f"it has the character {c!r} outside a string")
        if c == ";":
            if sql[i + 1:].strip():
                _reject("it has more than one statement")
            return sql[:i]
        if c == "(":
            depth += 1
            if depth > MAX_PARENTHESES:
                _reject(f"it is nested too deeply (more than {MAX_PARENTHESES} levels of parentheses)")
        elif c == ")":
            depth -= 1
            if depth < 0:
                _reject("it has unbalanced parentheses")
        i += 1
    if depth:
        _reject("it has unbalanced parentheses")
    return sql


def _snippet(node: exp.Expression) -> str:
    """The start of ``node`` as SQL, for a message (sqlglot's generator recurses: a long chain of NOTs
    under a rejected node could run out of stack)."""
    try:
        return node.sql(dialect="postgres")[:60]
    except RecursionError:
        return type(node).__name__


def _function_name(node: exp.Expression) -> str:
    if isinstance(node, exp.Anonymous):
        return node.name.lower()
    match = re.match(r"[\w.]+", _snippet(node))
    return (match.group(0) if match else node.sql_name()).lower()


def _not_function(name: str) -> str:
    return f"it calls {name}, which is not one of keqa's functions"


_FUNCTIONS_HINT = ("programs may call keqa." + ", keqa.".join(sorted(FUNCTIONS))
                   + " and cardinality, array_length, count, coalesce")


def _describe(node: exp.Expression) -> str:
    """Why ``node`` (which is not allowed where it is) makes the program unacceptable."""
    if type(node) in _WORDS:
        return f"it has {_WORDS[type(node)]}"
    if isinstance(node, exp.Cast):
        return f"it has a cast (::{_snippet(node.to).lower()})"
    if isinstance(node, exp.Func):
        return _not_function(_function_name(node))
    return f"it has {_snippet(node)!r}, which is no part of keqa's programs"


def _refusal(node: exp.Expression, root: exp.Expression) -> str | None:
    """Why ``node`` may not be in a program, or None if it may."""
    kind = type(node)
    if kind not in _ALLOWED or (kind is exp.Select and node is not root):
        return _describe(node)
    for key, value in node.args.items():
        if value is None or value is False or (isinstance(value, list) and not value):
            continue
        if key not in _ALLOWED[kind]:
            part = value[0] if isinstance(value, list) else value
            return _describe(part) if isinstance(part, exp.Expression) else _describe(node)
    if kind is exp.Anonymous and node.name.lower() not in FUNCTIONS:
        return _not_function(node.name.lower())
    if kind is exp.Dot:
        schema, function = node.this, node.expression
        if not (isinstance(schema, exp.Identifier) and schema.name.lower() == "keqa"
                and isinstance(function, exp.Anonymous) and function.name.lower() in FUNCTIONS):
            if isinstance(function, exp.Func):
                return _not_function(f"{_snippet(schema).lower()}.{_function_name(function)}")
            return f"it has {_snippet(node)!r}, which is no part of keqa's programs"
    if kind is exp.Table:
        db = node.args.get("db")
        name = _snippet(node).lower()
        if not isinstance(node.this, exp.Identifier) or node.name.lower() not in VIEWS or (
                db is not None and db.name.lower() != "keqa"):
            return f"it reads {name}, which is not one of keqa's views"
    if kind is exp.Column and node.name.lower() not in COLUMNS:
        return f"it names {node.name}, which is no column of keqa's views"
    if kind is exp.Literal and not node.is_string and not node.name.isdigit():
        return f"it has the number {node.name}; programs' numbers are integers"
    return None


def _tokens(sql: str) -> list[tuple]:
    """The tokens of ``sql`` as comparable values: keywords and names in any case, <> and != alike."""
    return [t.token_type if t.token_type == TokenType.NEQ else
            (t.token_type, t.text if t.token_type == TokenType.STRING else t.text.lower())
            for t in sqlglot.tokenize(sql, dialect="postgres")]


def check(sql: str) -> str:
    """The program as it will run (regenerated by sqlglot, keqa's names schema-qualified), or
    ProgramRejected naming why it may not run."""
    if not isinstance(sql, str):
        _reject(f"it is a {type(sql).__name__}, not text")
    if not sql.strip():
        _reject("it is empty")
    if len(sql) > MAX_LENGTH:
        _reject(f"it is longer than {MAX_LENGTH} characters")
    text = _scan(sql)
    if not text.strip():
        _reject("it is empty")
    first = re.match(r"\s*([A-Za-z_]+)", text)
    word = first.group(1).upper() if first else ""
    if word not in ("SELECT", "WITH"):  # before parsing: sqlglot logs a warning for what it cannot parse
        _reject(f"it {_STATEMENTS.get(word, 'is not a SELECT')} ({word or text.strip()[:20]})")
    try:
        statements = [s for s in sqlglot.parse(text, dialect="postgres") if s is not None]
    except SqlglotError as err:
        message = str(err).strip().splitlines()[0]
        if "recursion depth" in message:  # sqlglot's parser recurses, a level for each NOT, say
            _reject("it is nested too deeply")
        _reject(f"it is not valid SQL: {message}")
    except RecursionError:
        _reject("it is nested too deeply")
    if len(statements) != 1:
        _reject("it has more than one statement" if statements else "it is empty")
    tree = statements[0]
    for node in tree.walk():
        if isinstance(node, _WRITES):  # in a WITH clause, say: the clearest reason there is
            verb = (node.name if isinstance(node, exp.Command) else node.key.replace("table", "")).upper()
            _reject(f"it {_STATEMENTS.get(verb, 'is not a SELECT')} ({verb})")
    if not isinstance(tree, exp.Select):
        _reject(_describe(tree) if type(tree) in _WORDS else "it is not a SELECT")
    if not tree.expressions:
        _reject("it selects nothing")
    stack = [(tree, 1)]
    while stack:
        node, depth = stack.pop()
        if depth > MAX_DEPTH:
            _reject(f"it is nested too deeply (more than {MAX_DEPTH} levels)")
        reason = _refusal(node, tree)
        if reason:
            _reject(reason, hint=_FUNCTIONS_HINT if reason.startswith("it calls") else None)
        stack.extend((child, depth + 1) for child in node.iter_expressions())
    # sqlglot reads some garbage leniently ("SELECT AS x", "x IN", "ANY x") and would regenerate it
    # as something else: what runs must be what the program says, token for token.
    regenerated = tree.sql(dialect="postgres", comments=False)
    if _tokens(regenerated) != _tokens(text):
        _reject(f"it is not well-formed SQL (sqlglot reads it as {regenerated[:80]!r})")
    for function in list(tree.find_all(exp.Anonymous)):
        if not isinstance(function.parent, exp.Dot):
            function.replace(exp.Dot(this=exp.to_identifier("keqa"), expression=function.copy()))
    for table in tree.find_all(exp.Table):
        table.set("db", exp.to_identifier("keqa"))
    return tree.sql(dialect="postgres", comments=False)  # the scan let none in; none can come out


def _first_line(err: Exception) -> str:
    lines = str(err).strip().splitlines()
    return lines[0] if lines else type(err).__name__


_sandboxes: dict[str, psycopg.Connection] = {}


def _sandbox_conninfo(conn: psycopg.Connection) -> str:
    """The caller's server and database, as keqa_sandbox (or KEQA_SANDBOX_URL where set)."""
    if os.environ.get(SANDBOX_URL):
        return os.environ[SANDBOX_URL]
    params = conn.info.get_parameters()
    params.pop("password", None)
    params["user"] = SANDBOX_ROLE
    if os.environ.get(SANDBOX_PASSWORD):
        params["password"] = os.environ[SANDBOX_PASSWORD]
    params.setdefault("dbname", conn.info.dbname)
    params.setdefault("port", str(conn.info.port))
    if conn.info.host:
        params.setdefault("host", conn.info.host)
    return psycopg.conninfo.make_conninfo(**params)


def _sandbox_hint() -> str:
    return (f"apply keqa's migrations (keqa db migrate); on your own server an administrator creates the "
            f"login role {SANDBOX_ROLE} (README, Security), and {SANDBOX_URL} or {SANDBOX_PASSWORD} says how it "
            "logs in")


def sandbox(conn: psycopg.Connection) -> psycopg.Connection:
    """The connection programs run on: logged in as keqa_sandbox on the caller's database, checked to
    be no superuser, a member of no role, and READ ONLY by default. One per database, reused."""
    conninfo = _sandbox_conninfo(conn)
    box = _sandboxes.get(conninfo)
    if box is not None and not box.closed and box.info.transaction_status == psycopg.pq.TransactionStatus.IDLE:
        return box
    if box is not None:
        box.close()
    try:
        box = psycopg.connect(conninfo, connect_timeout=10)
    except psycopg.Error as err:
        raise DatabaseUnavailable(f"cannot log in as {SANDBOX_ROLE} to run programs: {_first_line(err)}",
                                  hint=_sandbox_hint()) from None
    try:
        with box.transaction(force_rollback=True):
            state = box.execute(
                "SELECT r.rolsuper OR r.rolcreaterole OR r.rolcreatedb OR r.rolreplication OR r.rolbypassrls, "
                "EXISTS (SELECT FROM pg_auth_members m WHERE m.member = r.oid), "
                "current_setting('default_transaction_read_only'), current_user = session_user "
                "FROM pg_roles r WHERE r.rolname = current_user").fetchone()
    except psycopg.Error as err:
        box.close()
        raise KeqaError(f"cannot check the role {SANDBOX_ROLE}: {_first_line(err)}", hint=_sandbox_hint()) from None
    if state is None or state[0] or state[1] or state[2] != "on" or not state[3]:
        box.close()
        raise KeqaError(f"the role programs would run as may hold more than they may: it must be no superuser, "
                        "a member of no role and READ ONLY by default", hint=_sandbox_hint())
    _sandboxes[conninfo] = box
    return box


def _execute(conn: psycopg.Connection, sql: str, room: str, graph: str = "gt", run: int | None = None,
             timeout_ms: int = 2000) -> tuple[list[str], list[tuple]]:
    """Run ``sql`` as it is, in the sandbox: on a connection of its own as keqa_sandbox, one statement
    (the extended protocol), READ ONLY, under a statement timeout, on ``room``'s graph, always rolled
    back. Returns (column names, rows). Does not check the program: callers pass it through check()
    first. The program reads what is committed: the caller's own open transaction is not its to see."""
    if graph not in ("gt", "memory"):
        raise BadInput(f"unknown graph {graph!r}", hint="the graph is 'gt' (ground truth) or 'memory'")
    if graph == "memory" and run is None:
        raise BadInput("the memory graph needs a run")
    if run is not None and (not isinstance(run, int) or isinstance(run, bool)):
        raise BadInput(f"a run is a run id (an integer), not {run!r}")
    if not isinstance(timeout_ms, int) or timeout_ms < 1:
        raise BadInput(f"the timeout must be a whole number of milliseconds >= 1, not {timeout_ms!r}")
    if conn.info.transaction_status == psycopg.pq.TransactionStatus.INERROR:
        raise KeqaError("the connection's transaction has failed", hint="roll it back before running a program")
    from keqa.kg import meaning

    meaning.prepare(conn, sql)    # the sandbox cannot embed a phrase no words link; this links it by meaning
    box = sandbox(conn)
    with box.transaction(force_rollback=True), box.cursor(row_factory=tuple_row) as cur:
        try:
            cur.execute("SET TRANSACTION READ ONLY")
            found = cur.execute(
                "SELECT EXISTS (SELECT FROM keqa.scene_rooms WHERE room_id = %s), "
                "EXISTS (SELECT FROM keqa.memory_runs WHERE room_id = %s AND run_id = %s), "
                "set_config('statement_timeout', %s, true), set_config('keqa.room', %s, true), "
                "set_config('keqa.graph', %s, true), set_config('keqa.run', %s, true)",
                (room, room, run, str(timeout_ms), room, graph, "" if run is None else str(run))).fetchone()
        except psycopg.Error as err:
            raise KeqaError(f"cannot run programs as {SANDBOX_ROLE}: {_first_line(err)}", hint=_sandbox_hint()) from None
        if not found[0]:
            raise BadInput(f"unknown room {room}", hint="keqa scenes load puts rooms into the database")
        if graph == "memory" and not found[1]:
            raise BadInput(f"unknown run {run} of room {room}")
        try:
            # The extended protocol (binary results force it): PostgreSQL takes the text as one
            # statement and refuses a second; no parameters, so psycopg sends the text as it is.
            cur.execute(sql, binary=True)
            columns = [c.name for c in cur.description or []]
            return columns, cur.fetchall()
        except psycopg.errors.QueryCanceled as err:
            if "statement timeout" not in str(err):  # cancelled by the user, say
                raise ProgramFailed(f"the program was cancelled: {_first_line(err)}") from None
            raise ProgramFailed(f"the program took longer than {timeout_ms} ms") from None
        except psycopg.Error as err:
            raise ProgramFailed(f"the program failed: {_first_line(err)}") from None


def run_answer(conn: psycopg.Connection, sql: str, room: str, graph: str = "gt", run: int | None = None,
               timeout_ms: int = 2000):
    """The answer an answer program gives in ``room``: the value of its one column of its one row
    (jsonb as Python lists and dicts)."""
    columns, rows = _execute(conn, check(sql), room, graph, run, timeout_ms)
    if len(rows) != 1 or len(columns) != 1:
        raise ProgramFailed(f"an answer program gives one value; this one gave {len(rows)} row(s) "
                            f"of {len(columns)} column(s)")
    return rows[0][0]


def run_plan(conn: psycopg.Connection, sql: str, room: str, graph: str = "gt", run: int | None = None,
             timeout_ms: int = 2000) -> list[dict]:
    """The rows a plan program selects, as dicts by column name."""
    columns, rows = _execute(conn, check(sql), room, graph, run, timeout_ms)
    return [dict(zip(columns, row)) for row in rows]
