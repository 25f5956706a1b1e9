"""Turning syntax trees into English, with the surface forms of grammar.toml.

Rendering also returns the words it used for each filter (``Words``): the programs quote exactly
these, so every phrase a program passes to the database is a substring of the question.
"""

from __future__ import annotations

import random
import re
from dataclasses import dataclass
from functools import cached_property

from keqa.dataset.grammar import Grammar
from keqa.dataset.trees import Filter, Group, Knowledge, Question


_PLACEHOLDER = re.compile(r"\{([a-z0-9]+(?::[a-z]+)?)\}")


def target_article(category: str, counts: dict[str, int]) -> str:
    """A relation's target in a room (``counts``: category -> objects): "the" where the room has
    exactly one object of the category, "a" otherwise."""
    return "the" if counts.get(category, 0) == 1 else "a"


def article_signature(q: Question, counts: dict[str, int]) -> str:
    """The articles a question's relation targets take in a room ("the a"). Balancing splits its
    units by them, so that "the" or "a" tells nothing of the answer."""
    return " ".join(target_article(f.target, counts) for f in q.filters() if f.target)


def fill(template: str, values: dict[str, str]) -> str:
    """Replace {name} and {name:form} placeholders (str.format would read ':form' as a format spec)."""
    return _PLACEHOLDER.sub(lambda m: values[m.group(1)], template)


@dataclass(frozen=True)
class Words:
    """Per filter, in tree order: the head's words (None for 'any object') and the target's."""

    heads: tuple[str | None, ...]
    targets: tuple[str | None, ...]


class Renderer:
    def __init__(self, grammar: Grammar, labels: dict[str, str]):
        self.grammar = grammar
        self.labels = labels

    @cached_property
    def inflect(self):
        # imported when words are first inflected: inflect takes seconds to import, and `keqa ask`
        # reads this module's Words without rendering a question
        import inflect

        return inflect.engine()

    # -- words ---------------------------------------------------------------------------------

    def noun(self, category: str, plural: bool) -> tuple[str, str]:
        """(what the question says, what the program quotes) for a category: ('knives', 'knives'),
        or for a mass noun ('loaves of bread', 'bread')."""
        label = self.labels[category]
        display = self.grammar.display.get(label, label)
        unit = self.grammar.units.get(label)
        if unit:
            return f"{self.inflect.plural_noun(unit) if plural else unit} of {display}", display
        word = self.plural(display) if plural else display
        return word, word

    def plural(self, noun_phrase: str) -> str:
        words = noun_phrase.split(" ")
        last = words[-1]
        plural = last + "s" if last.isupper() else self.inflect.plural_noun(last) or last  # CDs, TVs
        return " ".join(words[:-1] + [plural])

    def a(self, phrase: str) -> str:
        return self.inflect.a(phrase)

    def _noun_or_plural(self, x: str) -> str:
        """{x:a}: an article before a singular noun ("a refrigerator"), none before a plural."""
        last = x.split(" ")[-1]
        return x if self.inflect.singular_noun(last) else self.a(x)

    def _fill(self, form: str, plural: bool, x: str = "", noun: str = "") -> str:
        return fill(form, {
            "noun": noun, "x": x, "x:a": self._noun_or_plural(x) if x else "",
            "be": "are" if plural else "is", "have": "have" if plural else "has", "can": "can",
            "to": "for" if x.split(" ")[0].endswith("ing") else "to"})

    @staticmethod
    def pick(forms, rng: random.Random) -> str:
        """One of the forms; a single form draws nothing from rng (the dataset's texts depend on its draws)."""
        return forms[0] if len(forms) == 1 else rng.choice(forms)

    def generic(self, rng: random.Random, plural: bool) -> str:
        noun = rng.choice(self.grammar.generic_nouns)
        return self.inflect.plural_noun(noun) if plural else noun

    def relation(self, f: Filter, rng: random.Random, counts: dict[str, int] | None = None) -> tuple[str, str]:
        """("near the sink", "sink"): "the" where the room (``counts``: category -> objects) has
        exactly one object of the target's category, "a" otherwise; drawn where it is not known."""
        target, quoted = self.noun(f.target, plural=False)
        article = rng.choice(self.grammar.target_articles) if counts is None else target_article(f.target, counts)
        if article == "the":
            said = f"the {target}"
        else:   # a noun that is plural already takes no "a" ("near blinds")
            said = target if self.inflect.singular_noun(target.split(" ")[-1]) else self.a(target)
        return fill(rng.choice(self.grammar.relations[f.relation]), {"t": said}), quoted

    # -- noun phrases ----------------------------------------------------------------------------

    def filter_np(self, f: Filter, rng: random.Random, plural: bool, counts: dict[str, int] | None = None,
                  relation_first: bool = True) -> tuple[str, str | None, str | None]:
        """A filter as a noun phrase: (text, head words, target words). A knowledge clause with a
        relation says the relation first ("objects near the sink that are used to cut food"), so
        that the relation never reads as part of the clause ("used to cut food near the sink")."""
        if isinstance(f.head, Knowledge) and f.relation and relation_first:
            said, target = self.relation(f, rng, counts)
            clause = self._fill(rng.choice(self.grammar.knowledge[f.head.relation]["vp"]), plural, x=f.head.phrase)
            return f"{self.generic(rng, plural)} {said} that {clause}", f.head.phrase, target
        if f.head is None:
            text, head = self.generic(rng, plural), None
        elif isinstance(f.head, str):
            text, head = self.noun(f.head, plural)
        else:
            form = rng.choice(self.grammar.knowledge[f.head.relation]["np"])
            text = self._fill(form, plural, x=f.head.phrase, noun=self.generic(rng, plural))
            head = f.head.phrase
        target = None
        if f.relation:
            said, target = self.relation(f, rng, counts)
            text = f"{text} {said}"
        return text, head, target

    def group_np(self, g: Group, rng: random.Random, plural: bool,
                 counts: dict[str, int] | None = None) -> tuple[str, list, list]:
        """The group as a noun phrase; in the singular with its article ("an apple or a knife")."""
        if g.connector != "and":
            parts = [self.filter_np(f, rng, plural, counts) for f in g.filters]
            texts = [p[0] if plural else self.a(p[0]) for p in parts]
            long = len(texts) > 2 or any(f.relation or isinstance(f.head, Knowledge) for f in g.filters[:-1])
            text = texts[0] if len(texts) == 1 else fill(
                self.pick(self.grammar.long_unions if long else self.grammar.unions, rng),
                {"first": ", ".join(texts[:-1]), "last": texts[-1]})
            return text, [p[1] for p in parts], [p[2] for p in parts]
        # The intersection: one head, then every filter's clause ("objects that are used to cut
        # food and are near a sink").
        first = g.filters[0]
        if isinstance(first.head, str):
            noun, _ = self.noun(first.head, plural)
        else:
            noun = self.generic(rng, plural)
        clauses, heads, targets = [], [], []
        for f in g.filters:
            head = target = None
            if isinstance(f.head, str):
                head = self.noun(f.head, plural)[1]
            elif isinstance(f.head, Knowledge):
                form = rng.choice(self.grammar.knowledge[f.head.relation]["vp"])
                clauses.append(self._fill(form, plural, x=f.head.phrase))
                head = f.head.phrase
            if f.relation:
                said, target = self.relation(f, rng, counts)
                clauses.append(f"{'are' if plural else 'is'} {said}")
            heads.append(head)
            targets.append(target)
        text = fill(self.pick(self.grammar.intersections, rng), {
            "noun": noun, "clauses": self.pick(self.grammar.clause_joiners, rng).join(clauses)})
        return (text if plural else self.a(text)), heads, targets

    # -- questions -------------------------------------------------------------------------------

    def template(self, q: Question, rng: random.Random) -> str:
        """The question's frame, one of its type's."""
        return rng.choice(self.grammar.questions[f"comparing_{q.comparator}" if q.qtype == "comparing" else q.qtype])

    def question(self, q: Question, rng: random.Random, counts: dict[str, int] | None = None) -> tuple[str, Words]:
        """The question in words; ``counts`` (category -> objects in the room) chooses the targets' articles."""
        template = self.template(q, rng)
        heads, targets, slots = [], [], {}
        for i, g in enumerate(q.groups, start=1):
            name = "np" if len(q.groups) == 1 else f"np{i}"
            plural = f"{{{name}:pl}}" in template
            text, h, t = self.group_np(g, rng, plural, counts)
            slots[f"{name}:pl" if plural else f"{name}:a"] = text
            heads += h
            targets += t
        return fill(template, slots), Words(tuple(heads), tuple(targets))

    def answer_text(self, q: Question, answer) -> str:
        if q.qtype in ("existence", "comparing"):
            return "yes" if answer else "no"
        if q.qtype == "counting":
            return str(answer)
        return self.list_text(answer)

    def list_text(self, answer: list[tuple[str, int]]) -> str:
        """(category, count) pairs as words: "a loaf of bread, a tomato and 2 apples"."""
        if not answer:
            return "nothing"
        parts = [self.a(self.noun(c, False)[0]) if n == 1 else f"{n} {self.noun(c, True)[0]}" for c, n in answer]
        return parts[0] if len(parts) == 1 else ", ".join(parts[:-1]) + " and " + parts[-1]
