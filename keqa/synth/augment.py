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
"""

from __future__ import annotations

import dataclasses
import random
import tomllib
from functools import lru_cache
from pathlib import Path

from keqa.dataset import programs
from keqa.dataset.grammar import Grammar, load_grammar
from keqa.dataset.render import Renderer
from keqa.dataset.trees import Filter, Group, Knowledge, Question
from keqa.kg.curate import read_clauses
from keqa.synth.actions import Decoded, program_tree, target_of

PARAPHRASES = Path(__file__).parent / "paraphrase.toml"
PRONOUNS = {"anything": "things", "something": "things"}   # generic heads that take no article
OTHER_PHRASE = 0.5      # of the knowledge clauses said again, those given another reviewed phrase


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


class _Renderer(Renderer):
    """The dataset's renderer, with pronoun heads: "anything used to cut food", plural "things"."""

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

    def say(self, tokens: list[str], decoded: Decoded, rng: random.Random) -> tuple[str, Decoded] | None:
        """Another question with the program of (tokens, decoded), and its target; None when the
        program names a word that is no category's."""
        q, _ = program_tree(decoded, tokens)
        tree = self._category_tree(q, rng)
        if tree is None:
            return None
        text, words = self.renderer.question(tree, rng)
        if rng.random() < 0.15:
            text = rng.choice(self.fillers["before"]) + text[0].lower() + text[1:]
        if rng.random() < 0.15:
            text = text[:-1] + rng.choice(self.fillers["after"]) + text[-1]
        if rng.random() < 0.2:                      # people often leave the question mark off
            text = text.rstrip("?.")
        target = target_of(text, programs.answer_sql(tree, words))
        return (text, target[1]) if target else None
