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
    target_articles: list[str]
    knowledge: dict[str, dict]          # relation -> {hops, np, vp}
    counting_answers: list[int]
    enumerating_objects: list[int]
    # How groups join their filters: {noun} and {clauses} for an intersection, {first} (the
    # filters but the last, comma-joined) and {last} for a union. The dataset's grammar has one
    # form of each; the training-only paraphrase grammar (keqa/synth/paraphrase.toml) has more.
    intersections: tuple[str, ...] = ("{noun} that {clauses}",)
    clause_joiners: tuple[str, ...] = (" and ",)
    unions: tuple[str, ...] = ("{first} or {last}",)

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
        target_articles=data["targets"]["article"],
        knowledge=data["knowledge"],
        counting_answers=data["answers"]["counting"],
        enumerating_objects=data["answers"]["enumerating_objects"],
    )
