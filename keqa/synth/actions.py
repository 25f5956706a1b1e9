"""The program grammar as a sequence of decisions, the target our model decodes.

An answer program of keqa (keqa/dataset/programs.py writes them) is fully told by a short
sequence of actions, with the phrases it quotes copied from the question as spans of its tokens:

    counting  or2  with:UsedFor [play music]  norel  named [pillows]  rel:on [bed]

that is: the question type; per group its connector and number of filters; per filter its head
(a category named by words, a knowledge clause with its relation, or any object), the head's
words, and its scene relation with the target's words. Both programs, the answer SQL and the
plan SQL, are compiled from it by the same code that writes the dataset's, so a decoded
sequence that follows this grammar is always a well-formed pair of programs.

``parse_answer_sql`` reads a program back into actions (for training); ``ProgramState`` says at
every step which actions may come next (for constrained decoding).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

from keqa.dataset import programs
from keqa.dataset.grammar import load_grammar
from keqa.dataset.render import Words
from keqa.dataset.trees import SCENE_RELATIONS, Filter, Group, Knowledge, Question
from keqa.errors import BadInput

QTYPES = ("existence", "counting", "compare:more", "compare:less", "enumerating")
GROUPS = ("one", "and2", "and3", "or2", "or3")
KNOWLEDGE_RELATIONS = tuple(load_grammar().knowledge)
HEADS = ("named", "any") + tuple(f"with:{r}" for r in KNOWLEDGE_RELATIONS)
RELATIONS = ("norel",) + tuple(f"rel:{r}" for r in SCENE_RELATIONS)
SPAN = "<span>"          # a copied phrase: a start and an end token of the question
ACTIONS = QTYPES + GROUPS + HEADS + RELATIONS + ("<end>",)
MAX_SPAN = 6             # tokens a copied phrase may have

_TOKEN = re.compile(r"[A-Za-z0-9]+|[^\sA-Za-z0-9]")


def tokenize(question: str) -> list[str]:
    """The question's words and punctuation, as they are written (spans are copied from these)."""
    return _TOKEN.findall(question)


@dataclass
class Decoded:
    """A program as actions: ``actions`` with SPAN where a phrase is copied, ``spans`` in order."""

    actions: list[str] = field(default_factory=list)
    spans: list[tuple[int, int]] = field(default_factory=list)      # inclusive token positions
    confidence: float = 1.0      # the model's least sure step: the probability it gave its choice


class ProgramState:
    """Where a partial action sequence stands in the grammar: what may come next."""

    def __init__(self):
        self.phase = "qtype"
        self.groups_left = 0
        self.filters_left = 0
        self.first_filter = True
        self.connector = None
        self.head = None
        self.done = False

    def allowed(self) -> tuple[str, ...]:
        """The actions that may come next, or (SPAN,) when a phrase must be copied."""
        if self.phase == "qtype":
            return QTYPES
        if self.phase == "group":
            return GROUPS
        if self.phase == "head":
            if self.connector == "and" and not self.first_filter:
                return tuple(h for h in HEADS if h != "named")     # an intersection names one category, first
            return HEADS
        if self.phase in ("head_span", "target_span"):
            return (SPAN,)
        if self.phase == "relation":
            return RELATIONS[1:] if self.head == "any" else RELATIONS   # 'any object' needs a relation
        return ("<end>",)

    def push(self, action: str) -> None:
        if action not in self.allowed():
            raise BadInput(f"{action!r} cannot come here in a program (expected one of {self.allowed()})")
        if self.phase == "qtype":
            self.groups_left = 2 if action.startswith("compare") else 1
            self.phase = "group"
        elif self.phase == "group":
            self.connector = None if action == "one" else action[:-1]
            self.filters_left = 1 if action == "one" else int(action[-1])
            self.first_filter = True
            self.phase = "head"
        elif self.phase == "head":
            self.head = action
            self.phase = "relation" if action == "any" else "head_span"
        elif self.phase == "head_span":
            self.phase = "relation"
        elif self.phase == "relation":
            self.phase = "target_span" if action != "norel" else self._next_filter()
        elif self.phase == "target_span":
            self.phase = self._next_filter()
        elif self.phase == "end":
            self.done = True

    def _next_filter(self) -> str:
        self.filters_left -= 1
        self.first_filter = False
        if self.filters_left:
            return "head"
        self.groups_left -= 1
        return "group" if self.groups_left else "end"


def program_tree(decoded: Decoded, tokens: list[str]) -> tuple[Question, Words]:
    """The syntax tree a complete action sequence says, with the copied phrases as its words.
    A named head's value is its words here ('knives'), not a category: the database resolves them."""
    phrases = iter(" ".join(tokens[a:b + 1]) for a, b in decoded.spans)
    steps = iter(a for a in decoded.actions if a != SPAN)
    qtype = next(steps)
    groups, heads, targets = [], [], []
    for _ in range(2 if qtype.startswith("compare") else 1):
        shape = next(steps)
        filters = []
        for _ in range(1 if shape == "one" else int(shape[-1])):
            head = next(steps)
            words = None if head == "any" else next(phrases)
            relation = next(steps)
            target = None if relation == "norel" else next(phrases)
            value = (None if head == "any" else words if head == "named"
                     else Knowledge(head[5:], "", words, load_grammar().hops(head[5:])))
            filters.append(Filter(value, *((relation[4:], target) if target else ())))
            heads.append(words)
            targets.append(target)
        groups.append(Group(tuple(filters), None if shape == "one" else shape[:-1]))
    if qtype.startswith("compare"):
        q = Question("comparing", tuple(groups), qtype.split(":")[1])
    else:
        q = Question(qtype, tuple(groups))
    return q, Words(tuple(heads), tuple(targets))


def compile_programs(decoded: Decoded, tokens: list[str]) -> tuple[str, str]:
    """(answer SQL, plan SQL) of a complete action sequence over the question's tokens."""
    q, words = program_tree(decoded, tokens)
    return programs.answer_sql(q, words), programs.plan_sql(q, words)


# -- reading a program back into actions -----------------------------------------------------

_SQL_TOKEN = re.compile(r"'(?:[^']|'')*'|\d+|[A-Za-z_][A-Za-z_0-9.]*|>|<|\(|\)|,")


class _Reader:
    def __init__(self, sql: str):
        self.tokens = _SQL_TOKEN.findall(sql)
        self.i = 0

    def take(self, expected: str | None = None) -> str:
        if self.i >= len(self.tokens):
            raise ValueError("the program ends early")
        tok = self.tokens[self.i]
        if expected is not None and tok != expected:
            raise ValueError(f"expected {expected!r}, found {tok!r}")
        self.i += 1
        return tok

    def string(self) -> str:
        tok = self.take()
        if not tok.startswith("'"):
            raise ValueError(f"expected a string, found {tok!r}")
        return tok[1:-1].replace("''", "'")

    def objects(self) -> list[tuple]:
        """An object-set expression as its filters: [(head, words, relation, target)], and the
        connector that joins them."""
        fn = self.take()
        self.take("(")
        if fn in ("keqa.objects_or", "keqa.objects_and"):
            left = self.objects()
            self.take(",")
            right = self.objects()
            self.take(")")
            connector = fn.split("_")[1]
            for side in (left, right):
                if side[1] not in (None, connector):
                    raise ValueError("mixed connectors in one group")
            return [left[0] + right[0], connector]
        if fn == "keqa.objects_all":
            self.take(")")
            return [[("any", None, "norel", None)], None]
        if fn == "keqa.objects_named":
            words = self.string()
            self.take(")")
            return [[("named", words, "norel", None)], None]
        if fn == "keqa.objects_with":
            relation = self.string()
            self.take(",")
            words = self.string()
            self.take(",")
            self.take()
            self.take(")")
            return [[(f"with:{relation}", words, "norel", None)], None]
        if fn == "keqa.objects_related":
            (inner,), _ = self.objects()
            self.take(",")
            relation = self.string()
            self.take(",")
            self.take("keqa.objects_named")
            self.take("(")
            target = self.string()
            self.take(")")
            self.take(")")
            return [[(inner[0], inner[1], f"rel:{relation}", target)], None]
        raise ValueError(f"unknown function {fn}")


def program_phrases(sql: str) -> tuple[list[str], list[str]]:
    """(actions without spans, the phrases in order) of an answer program."""
    r = _Reader(sql)
    r.take("SELECT")
    groups = []
    if r.tokens[r.i] == "keqa.enumerate_objects":
        r.take()
        r.take("(")
        groups.append(r.objects())
        r.take(")")
        qtype = "enumerating"
    else:
        r.take("cardinality")
        r.take("(")
        groups.append(r.objects())
        r.take(")")
        rest = r.tokens[r.i:]
        if rest == [">", "0"]:
            qtype = "existence"
        elif not rest:
            qtype = "counting"
        else:
            qtype = "compare:more" if r.take() == ">" else "compare:less"
            r.take("cardinality")
            r.take("(")
            groups.append(r.objects())
            r.take(")")
        r.i = len(r.tokens) if qtype == "existence" else r.i
    if r.i != len(r.tokens):
        raise ValueError("trailing tokens")
    actions, phrases = [qtype], []
    for filters, connector in groups:
        actions.append("one" if connector is None else f"{connector}{len(filters)}")
        for head, words, relation, target in filters:
            actions.append(head)
            if words is not None:
                actions.append(SPAN)
                phrases.append(words)
            actions.append(relation)
            if target is not None:
                actions.append(SPAN)
                phrases.append(target)
    actions.append("<end>")
    return actions, phrases


def locate(phrases: list[str], tokens: list[str]) -> list[tuple[int, int]] | None:
    """Token spans of the phrases in the question, in order where they can be; None if one is missing."""
    lowered = [t.lower() for t in tokens]
    spans, start = [], 0
    for phrase in phrases:
        words = tokenize(phrase.lower())
        n = len(words)
        hits = [i for i in range(len(lowered) - n + 1) if lowered[i:i + n] == words]
        if not hits:
            return None
        after = [i for i in hits if i >= start]
        i = after[0] if after else hits[0]
        spans.append((i, i + n - 1))
        start = i + n
    return spans


def target_of(question: str, answer_sql: str) -> tuple[list[str], Decoded] | None:
    """The training target of a (question, answer program) pair: its tokens and actions, or None
    when the program does not read back from the question's words."""
    tokens = tokenize(question)
    try:
        actions, phrases = program_phrases(answer_sql)
    except ValueError:
        return None
    spans = locate(phrases, tokens)
    if spans is None:
        return None
    return tokens, Decoded(actions, spans)
