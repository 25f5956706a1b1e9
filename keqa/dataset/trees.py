"""Syntax trees of K-EQA questions, the one source both programs, the text and the answer come from.

A question applies a type to groups of object filters; a filter is a head (a category, a
knowledge clause, or any object) with an optional scene relation to a target category. Trees are
frozen and hashable: ``key()`` names a question's meaning, whatever words say it, and balancing
counts answers per key.
"""

from __future__ import annotations

from dataclasses import dataclass

QUESTION_TYPES = ("existence", "counting", "comparing", "enumerating")
SCENE_RELATIONS = ("in", "on", "above", "below", "near")
SUBSETS = ("keqa", "extension")


@dataclass(frozen=True)
class Knowledge:
    """A knowledge clause: the objects whose type has ``relation`` to ``entity`` ("used to cut food")."""

    relation: str      # ConceptNet relation name: 'UsedFor'
    entity: str        # '/c/en/cut_food'
    phrase: str        # its label, as the question says it: 'cut food'
    hops: int          # the chain the program allows (keqa.objects_with's max_hops)

    def key(self) -> str:
        return f"kg:{self.relation}:{self.entity}:{self.hops}"


@dataclass(frozen=True)
class Filter:
    head: str | Knowledge | None       # a category ('Apple'), a knowledge clause, or None: any object
    relation: str | None = None        # a scene relation to the target
    target: str | None = None          # the target's category

    def __post_init__(self):
        if (self.relation is None) != (self.target is None):
            raise ValueError("a relation needs a target and a target a relation")
        if self.head is None and self.relation is None:
            raise ValueError("'any object' needs a relation to narrow it")

    @property
    def head_kind(self) -> str:
        return "any" if self.head is None else "category" if isinstance(self.head, str) else "knowledge"

    def key(self) -> str:
        head = "any" if self.head is None else f"cat:{self.head}" if isinstance(self.head, str) else self.head.key()
        return head + (f"@{self.relation}:{self.target}" if self.relation else "")


@dataclass(frozen=True)
class Group:
    filters: tuple[Filter, ...]
    connector: str | None = None       # None for one filter; 'or' the union, 'and' the intersection

    def __post_init__(self):
        if (len(self.filters) > 1) != (self.connector is not None):
            raise ValueError("two or more filters take a connector, one takes none")
        if self.connector == "and" and any(f.head_kind == "category" for f in self.filters[1:]):
            raise ValueError("in an 'and' group only the first filter names a category")

    def key(self) -> str:
        return f" {self.connector} ".join(f.key() for f in self.filters)


@dataclass(frozen=True)
class Question:
    qtype: str
    groups: tuple[Group, ...]          # two for comparing, one otherwise
    comparator: str | None = None      # 'more' | 'less' for comparing

    def __post_init__(self):
        if self.qtype not in QUESTION_TYPES:
            raise ValueError(f"unknown question type {self.qtype!r}")
        if (self.qtype == "comparing") != (self.comparator is not None) or \
                len(self.groups) != (2 if self.qtype == "comparing" else 1):
            raise ValueError("comparing takes two groups and a comparator; other types one group")

    def key(self) -> str:
        cmp = f"{self.comparator}|" if self.comparator else ""
        return f"{self.qtype}|{cmp}" + " | ".join(g.key() for g in self.groups)

    def filters(self):
        for g in self.groups:
            yield from g.filters


def answer_class(question: Question, answer) -> str:
    """The answer as the paper's tags count it: Yes/No, the count, the number of objects listed."""
    if question.qtype in ("existence", "comparing"):
        return "Yes" if answer else "No"
    if question.qtype == "counting":
        return str(answer)
    return str(sum(n for _, n in answer))


def tag(question: Question, answer) -> str:
    """EXISTENCE_1_Yes, COUNTING_1_3, COMPARE_less_1_2_No, ENUMERATING_2_4: type, filters per group, answer."""
    sizes = "_".join(str(len(g.filters)) for g in question.groups)
    name = {"existence": "EXISTENCE", "counting": "COUNTING", "comparing": f"COMPARE_{question.comparator}",
            "enumerating": "ENUMERATING"}[question.qtype]
    return f"{name}_{sizes}_{answer_class(question, answer)}"


def language_features(question: Question) -> str:
    """What the sub-tag adds to the tag: the connectors and the scene relations, in order."""
    parts = [g.connector for g in question.groups if g.connector]
    parts += [f.relation or "none" for f in question.filters()]
    return "_".join(parts)


def subtag(question: Question, answer) -> str:
    return f"{tag(question, answer)}_{language_features(question)}"
