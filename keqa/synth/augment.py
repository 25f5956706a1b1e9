"""Training questions said another way: the same program, other words around its phrases.

The dataset says each construct of a question in a few ways (keqa/dataset/grammar.toml); a
model trained on those alone learns the frames by heart, and a user's "Do you see anything you
would use to cut food?" makes it copy frame words into the phrase. Augmentation reads a training
question's program back into its syntax tree, says the tree again with the wider forms of
paraphrase.toml (the dataset's renderer, another grammar), and writes the program of the new
words, so that question and program agree exactly as the dataset's do.

The curated graph asks about few clauses (keqa/kg/curated), so a model trained on its phrases
alone learns them by heart and cannot copy one it never saw; augmentation also puts in the
phrases of every clause the review read, kept or dropped (they are English a person says, even
where they answer nothing), so the pointer learns to copy whatever stands in a clause's place.

Some trees are said with another shape, as people ask: a union gains a third filter ("apples,
knives or mugs"), or its categories share one relation said once ("a mug or a plate on the
counter", "mugs and plates on the counter": the relation applies to every filter). The program
is written from the new tree, so question and program still agree.
"""

from __future__ import annotations

import dataclasses
import random
import re
import tomllib
from functools import lru_cache
from pathlib import Path

from keqa.dataset import programs
from keqa.dataset.grammar import Grammar, load_grammar
from keqa.dataset.render import Renderer, Words, fill
from keqa.dataset.trees import SCENE_RELATIONS, Filter, Group, Knowledge, Question
from keqa.kg.curate import read_clauses
from keqa.synth.actions import Decoded, program_tree, target_of

PARAPHRASES = Path(__file__).parent / "paraphrase.toml"
PRONOUNS = {"anything": "things", "something": "things", "stuff": "stuff"}   # generic heads that take no article
OTHER_PHRASE = 0.5      # of the knowledge clauses said again, those given another reviewed phrase
# Of the trees that can take them, the share said with (paraphrase.toml's sections):
THIRD = 0.3             # a third filter in a union of two
SHARED = 0.3            # one relation for a union's categories (a one-category group gains a second)
LOCATED = 0.3           # an existence frame that is the relation itself ([questions_located])
USED_FOR = 0.3          # a frame of what one does with the object ([questions_usedfor])
SPLIT = 0.3             # a frame with the relation after its verb ([questions_split])
CONTRACTED = 0.3        # contractions ([contractions])


@lru_cache(maxsize=1)
def _paraphrases() -> dict:
    return tomllib.loads(PARAPHRASES.read_text())


@lru_cache(maxsize=1)
def reviewed_phrases() -> dict[str, tuple[str, ...]]:
    """Relation -> the phrases of the review's clauses (keqa/kg/curated/clauses.tsv), kept or dropped."""
    phrases: dict[str, set[str]] = {}
    for c in read_clauses():
        if c.phrase:
            phrases.setdefault(c.relation, set()).add(c.phrase)
    return {r: tuple(sorted(p)) for r, p in phrases.items()}


@lru_cache(maxsize=1)
def paraphrase_grammar() -> Grammar:
    """The dataset's grammar with paraphrase.toml's sections in place of its own."""
    base = load_grammar()
    data = _paraphrases()
    knowledge = {r: {**base.knowledge[r], **data["knowledge"].get(r, {})} for r in base.knowledge}
    return dataclasses.replace(
        base, questions=data["questions"], generic_nouns=data["nouns"]["generic"],
        relations=data["relations"], target_articles=tuple(data["targets"]["article"]), knowledge=knowledge,
        **{k: tuple(v) for k, v in data["groups"].items()})


def _gerund(phrase: str) -> bool:
    return phrase.split(" ")[0].endswith("ing")


def _fits(form: str, x: str) -> bool:
    """Whether a form takes the phrase: {x:verb} one that does not start with a gerund, {x:ing} one that does."""
    return not ("{x:verb}" in form and _gerund(x) or "{x:ing}" in form and not _gerund(x))


class _Renderer(Renderer):
    """The dataset's renderer, with pronoun heads ("anything used to cut food", plural "things"),
    the training forms' own placeholders, other articles before a target ("my desk"), and unions
    said as people say them."""

    def __init__(self, grammar: Grammar, labels: dict[str, str]):
        super().__init__(grammar, labels)
        data = _paraphrases()
        self.located, self.used_for, self.split = (data[k] for k in ("questions_located", "questions_usedfor",
                                                                     "questions_split"))
        # a knowledge form that does not take a phrase gives way to the first form of its list
        self.fallback = {form: forms[0] for k in grammar.knowledge.values() for forms in (k["np"], k["vp"])
                         for form in forms}
        self.qtype = None

    def _fill(self, form: str, plural: bool, x: str = "", noun: str = "") -> str:
        if not _fits(form, x):
            form = self.fallback[form]
        if form.startswith("{x} {noun}") and noun in PRONOUNS:    # "anything sharp", not "sharp anything"
            form = "{noun} {x}" + form[len("{x} {noun}"):]
        form = form.replace("{x:verb}", "{x}").replace("{x:ing}", "{x}").replace("{s}", "" if plural else "s")
        return super()._fill(form, plural, x, noun)

    def relation(self, f: Filter, rng: random.Random, counts: dict[str, int] | None = None) -> tuple[str, str]:
        article = rng.choice(self.grammar.target_articles)
        if article in ("a", "the"):
            return super().relation(f, rng, {f.target: int(article == "the")})
        target, quoted = self.noun(f.target, plural=False)
        return fill(rng.choice(self.grammar.relations[f.relation]), {"t": f"{article} {target}"}), quoted

    def group_np(self, g: Group, rng: random.Random, plural: bool, counts=None) -> tuple[str, list, list]:
        """A union as people say it: "A, B or C", "A or B or C"; categories that share a relation say it
        once ("a mug or a plate on the counter"), and may join with "and" ("mugs and plates on the
        counter": a list of what to count, not an intersection, which names one category)."""
        if g.connector != "or":
            return super().group_np(g, rng, plural, counts)
        first = g.filters[0]
        shared = first.relation is not None and all(
            isinstance(f.head, str) and (f.relation, f.target) == (first.relation, first.target) for f in g.filters)
        if not shared and rng.random() < 0.5:
            return super().group_np(g, rng, plural, counts)
        parts = [self.filter_np(Filter(f.head) if shared else f, rng, plural, counts) for f in g.filters]
        texts = [p[0] if plural else self.a(p[0]) for p in parts]
        word = "and" if shared and rng.random() < 0.4 else "or"
        joined = f" {word} ".join(texts) if rng.random() < 0.4 else f"{', '.join(texts[:-1])} {word} {texts[-1]}"
        targets = [p[2] for p in parts]
        if shared:
            said, target = self.relation(first, rng, counts)
            joined, targets = f"{joined} {said}", [target] * len(parts)
        return joined, [p[1] for p in parts], targets

    def template(self, q: Question, rng: random.Random) -> str:
        self.qtype = q.qtype
        filters = q.groups[0].filters
        if q.qtype == "existence" and all(f.relation and not isinstance(f.head, Knowledge) for f in filters) \
                and rng.random() < LOCATED:
            return rng.choice(self.located["existence"])
        return super().template(q, rng)

    def question(self, q: Question, rng: random.Random, counts=None) -> tuple[str, Words]:
        draw = rng.random()
        said = (self._used_for(q, rng, counts) if draw < USED_FOR else
                self._split(q, rng, counts) if draw < USED_FOR + SPLIT else None)
        return said or super().question(q, rng, counts)

    def _split(self, q: Question, rng: random.Random, counts) -> tuple[str, Words] | None:
        """A question of one filter with a relation, the relation said after the frame's verb ("How
        many apples are there on the counter?"); None where the question is not such."""
        f = q.groups[0].filters[0]
        if q.qtype not in self.split or len(q.groups[0].filters) > 1 or f.relation is None:
            return None
        frame = rng.choice([t for t in self.split[q.qtype] if "{head" in t or f.head is None])
        plural = "{head:pl}" in frame
        if f.head is None:
            head, words = self.generic(rng, plural), None
        else:
            head, words, _ = self.filter_np(Filter(f.head), rng, plural, counts)
            head = head if plural else self.a(head)
        said, target = self.relation(f, rng, counts)
        return fill(frame, {"head:pl": head, "head:a": head, "rel": said}), Words((words,), (target,))

    def _used_for(self, q: Question, rng: random.Random, counts) -> tuple[str, Words] | None:
        """A question of one UsedFor clause said as what one would do with the object ("What could I
        cut food with around here?"); None where the question is not such or no frame takes its phrase."""
        f = q.groups[0].filters[0]
        if q.qtype not in self.used_for or len(q.groups[0].filters) > 1 or not isinstance(f.head, Knowledge) \
                or f.head.relation != "UsedFor":
            return None
        x = f.head.phrase
        frames = [t for t in self.used_for[q.qtype] if _fits(t, x) and ("{rel}" in t) == (f.relation is not None)]
        if not frames:
            return None
        values = {"x": x, "x:verb": x, "x:ing": x, "to": "for" if _gerund(x) else "to"}
        target = None
        if f.relation:
            values["rel"], target = self.relation(f, rng, counts)
        return fill(rng.choice(frames), values), Words((x,), (target,))

    def generic(self, rng: random.Random, plural: bool) -> str:
        noun = rng.choice(self.grammar.generic_nouns)
        return PRONOUNS.get(noun, self.inflect.plural_noun(noun)) if plural else noun

    def a(self, phrase: str) -> str:
        return phrase if phrase.split(" ")[0] in PRONOUNS else super().a(phrase)

    def filter_np(self, f: Filter, rng: random.Random, plural: bool, counts=None, relation_first: bool = True):
        """Sometimes the knowledge clause before the relation: "things used to cut food near the sink"."""
        return super().filter_np(f, rng, plural, counts, relation_first=rng.random() < 0.75)


class Augmenter:
    """Says training questions again; ``labels`` are keqa.object_categories' (category → label)."""

    def __init__(self, labels: dict[str, str]):
        self.renderer = _Renderer(paraphrase_grammar(), labels)
        self.fillers = _paraphrases()["fillers"]
        self.contractions = [(re.compile(rf"\b{long}\b"), short) for long, short in _paraphrases()["contractions"].items()]
        self.labels = sorted(labels)
        self.phrases = reviewed_phrases()
        # The words a program quotes for a category, singular and plural ('knife', 'knives',
        # 'bread' for "loaves of bread"), back to the category.
        self.categories = {}
        for category in labels:
            for plural in (False, True):
                self.categories.setdefault(self.renderer.noun(category, plural)[1].lower(), category)

    def _category_tree(self, q: Question, rng: random.Random) -> Question | None:
        """The tree with categories where the program has a category's words, and some knowledge
        clauses with another reviewed phrase of their relation; None if a category is unknown."""
        groups = []
        for g in q.groups:
            filters = []
            for f in g.filters:
                head, target = f.head, f.target
                if isinstance(head, str):
                    head = self.categories.get(head.lower())
                elif isinstance(head, Knowledge) and head.relation in self.phrases and rng.random() < OTHER_PHRASE:
                    head = dataclasses.replace(head, phrase=rng.choice(self.phrases[head.relation]))
                if target is not None:
                    target = self.categories.get(target.lower())
                if (isinstance(f.head, str) and head is None) or (f.target is not None and target is None):
                    return None
                filters.append(Filter(head, f.relation, target))
            groups.append(Group(tuple(filters), g.connector))
        return dataclasses.replace(q, groups=tuple(groups))

    def _reshaped(self, q: Question, rng: random.Random) -> Question:
        """The tree with some groups in another shape: a union of two with a third category, a
        union's categories (or one category and another) sharing one relation."""
        groups = []
        for g in q.groups:
            if g.connector == "or" and len(g.filters) == 2 and rng.random() < THIRD:
                g = Group(g.filters + (Filter(self._other(g, rng)),), "or")
            share = SHARED if g.connector else SHARED / 2     # a one-category group gains a second less often
            if g.connector != "and" and all(isinstance(f.head, str) for f in g.filters) and rng.random() < share:
                ref = next((f for f in g.filters if f.relation), None)
                relation, target = ((ref.relation, ref.target) if ref else
                                    (rng.choice(SCENE_RELATIONS), rng.choice(self.labels)))
                heads = [f.head for f in g.filters] + ([self._other(g, rng)] if len(g.filters) == 1 else [])
                g = Group(tuple(Filter(h, relation, target) for h in heads), "or")
            groups.append(g)
        return dataclasses.replace(q, groups=tuple(groups))

    def _other(self, g: Group, rng: random.Random) -> str:
        """A category that no filter of the group names."""
        named = {f.head for f in g.filters}
        return rng.choice([c for c in self.labels if c not in named])

    def say(self, tokens: list[str], decoded: Decoded, rng: random.Random,
            reshape: bool = True) -> tuple[str, Decoded] | None:
        """Another question with the program of (tokens, decoded) or, with ``reshape``, of a tree
        reshaped from it, and its target; None when the program names a word that is no category's."""
        q, _ = program_tree(decoded, tokens)
        tree = self._category_tree(q, rng)
        if tree is None:
            return None
        if reshape:
            tree = self._reshaped(tree, rng)
        text, words = self.renderer.question(tree, rng)
        if rng.random() < CONTRACTED:
            for long, short in self.contractions:
                text = long.sub(short, text)
        if rng.random() < 0.15:
            text = rng.choice(self.fillers["before"]) + text[0].lower() + text[1:]
        if rng.random() < 0.15:
            text = text[:-1] + rng.choice(self.fillers["after"]) + text[-1]
        if rng.random() < 0.2:                      # people often leave the question mark off
            text = text.rstrip("?.")
        target = target_of(text, programs.answer_sql(tree, words))
        return (text, target[1]) if target else None
