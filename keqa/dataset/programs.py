"""The two programs of a question, written from its syntax tree and the words the question used.

The answer program is one SELECT over the session room's scene graph in the object-set algebra of
the keqa extension (keqa.objects_named, objects_with, objects_related, objects_and, objects_or);
the plan program selects, from keqa.scene_priori_relations_joint, the (object, relation, object)
triplets where a relevant object may be. Both are scene-independent: the room is the session's
keqa.room. Every phrase they quote is a phrase of the question.
"""

from __future__ import annotations

from keqa.dataset.render import Words
from keqa.dataset.trees import Filter, Knowledge, Question


def literal(text: str) -> str:
    return "'" + text.replace("'", "''") + "'"


def _head_objects(f: Filter, head_words: str | None) -> str:
    if f.head is None:
        return "keqa.objects_all()"
    if isinstance(f.head, str):
        return f"keqa.objects_named({literal(head_words)})"
    k: Knowledge = f.head
    return f"keqa.objects_with({literal(k.relation)}, {literal(head_words)}, {k.hops})"


def _filter_objects(f: Filter, head_words: str | None, target_words: str | None) -> str:
    expr = _head_objects(f, head_words)
    if f.relation:
        expr = f"keqa.objects_related({expr}, {literal(f.relation)}, keqa.objects_named({literal(target_words)}))"
    return expr


def _groups(q: Question, words: Words) -> list[str]:
    out, i = [], 0
    for g in q.groups:
        exprs = []
        for f in g.filters:
            exprs.append(_filter_objects(f, words.heads[i], words.targets[i]))
            i += 1
        expr = exprs[0]
        for e in exprs[1:]:
            expr = f"keqa.objects_{g.connector}({expr}, {e})"
        out.append(expr)
    return out


def answer_sql(q: Question, words: Words) -> str:
    g = _groups(q, words)
    if q.qtype == "existence":
        return f"SELECT cardinality({g[0]}) > 0"
    if q.qtype == "counting":
        return f"SELECT cardinality({g[0]})"
    if q.qtype == "comparing":
        op = ">" if q.comparator == "more" else "<"
        return f"SELECT cardinality({g[0]}) {op} cardinality({g[1]})"
    return f"SELECT keqa.enumerate_objects({g[0]})"


def _head_categories(f: Filter, head_words: str | None) -> str | None:
    if f.head is None:
        return None
    if isinstance(f.head, str):
        return f"keqa.categories_named({literal(head_words)})"
    return f"keqa.categories_with({literal(f.head.relation)}, {literal(head_words)}, {f.head.hops})"


def plan_sql(q: Question, words: Words) -> str:
    """Where every relevant object can be: the priors of each filter's head (in its relation to its
    target, if it has one) and of each target itself."""
    conditions: list[str] = []
    for i, f in enumerate(q.filters()):
        head = _head_categories(f, words.heads[i])
        if f.relation:
            target = f"keqa.categories_named({literal(words.targets[i])})"
            parts = ([f"object1_category = ANY({head})"] if head else []) + [
                f"relation = {literal(f.relation)}", f"object2_category = ANY({target})"]
            conditions.append("(" + " AND ".join(parts) + ")")
            conditions.append(f"object1_category = ANY({target})")
        else:
            conditions.append(f"object1_category = ANY({head})")
    unique = list(dict.fromkeys(conditions))
    return "SELECT * FROM keqa.scene_priori_relations_joint WHERE " + " OR ".join(unique)
