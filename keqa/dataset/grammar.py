"""The question grammar (grammar.toml beside this file), loaded once."""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path


@dataclass(frozen=True)
class Grammar:
    questions: dict[str, list[str]]
    generic_nouns: list[str]
    display: dict[str, str]
    units: dict[str, str]
    relations: dict[str, list[str]]
    knowledge: dict[str, dict]          # relation -> {hops, np, vp}
    counting_answers: list[int]
    enumerating_objects: list[int]
    # How groups join their filters: {noun} and {clauses} for an intersection, {first} (the
    # filters but the last, comma-joined) and {last} for a union. The dataset's grammar has one
    # form of each; the training-only paraphrase grammar (keqa/synth/paraphrase.toml) has more.
    intersections: tuple[str, ...] = ("{noun} that {clauses}",)
    clause_joiners: tuple[str, ...] = (" and ",)
    unions: tuple[str, ...] = ("{first} or {last}",)
    # A union whose filters say more than a noun ("items over a houseplant that are a type of
    # switch, or shelves on a side table"): the comma before "or" ends the clause before it.
    long_unions: tuple[str, ...] = ("{first}, or {last}",)
    # A target's article where the room is not known (training's paraphrases): drawn from these.
    # Where it is, "the" says the room's one object of that category, "a" any other case.
    target_articles: tuple[str, ...] = ("a", "the")

    def hops(self, relation: str) -> int:
        return self.knowledge[relation]["hops"]


@lru_cache(maxsize=1)
def load_grammar() -> Grammar:
    data = tomllib.loads((Path(__file__).parent / "grammar.toml").read_text())
    return Grammar(
        questions=data["questions"],
        generic_nouns=data["nouns"]["generic"],
        display=data["nouns"]["display"],
        units=data["nouns"]["units"],
        relations=data["relations"],
        knowledge=data["knowledge"],
        counting_answers=data["answers"]["counting"],
        enumerating_objects=data["answers"]["enumerating_objects"],
    )
