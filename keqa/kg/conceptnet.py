"""Reading the three ConceptNet subsets into one normal form.

Each reader yields ``RawEdge``s with ConceptNet URIs (``/c/en/cut_food``) and relation URIs
(``/r/UsedFor``), whatever the file's own spelling: cn100k has CamelCase relations and lemmatised
phrases, twc lowercase relations and underscored terms, aloof full ConceptNet 5.6 URIs with sense
suffixes (``/c/en/alarm_clock/n``). Only English-English edges are kept.
"""

from __future__ import annotations

import csv
import re
from dataclasses import dataclass
from typing import Iterator

from keqa.data.sources import data_file

# ConceptNet 5's relations, and those of its older releases that cn100k still uses.
RELATIONS = [
    "RelatedTo", "FormOf", "IsA", "PartOf", "HasA", "UsedFor", "CapableOf", "AtLocation", "Causes",
    "HasSubevent", "HasFirstSubevent", "HasLastSubevent", "HasPrerequisite", "HasProperty",
    "MotivatedByGoal", "ObstructedBy", "Desires", "CreatedBy", "Synonym", "Antonym", "DistinctFrom",
    "DerivedFrom", "SymbolOf", "DefinedAs", "MannerOf", "LocatedNear", "HasContext", "SimilarTo",
    "EtymologicallyRelatedTo", "EtymologicallyDerivedFrom", "CausesDesire", "MadeOf", "ReceivesAction",
    "InstanceOf", "Entails", "NotDesires", "NotUsedFor", "NotCapableOf", "NotHasProperty", "NotIsA",
    "NotHasA", "NotMadeOf", "DesireOf", "InheritsFrom", "LocationOfAction", "HasPainCharacter",
    "HasPainIntensity",
    # ConceptNet's DBpedia relations
    "dbpedia/genre", "dbpedia/occupation", "dbpedia/genus", "dbpedia/product", "dbpedia/influencedBy",
    "dbpedia/field", "dbpedia/knownFor", "dbpedia/capital", "dbpedia/language",
]
SYMMETRIC = {"RelatedTo", "Synonym", "Antonym", "DistinctFrom", "LocatedNear", "SimilarTo",
             "EtymologicallyRelatedTo"}
_BY_LOWER = {name.split("/")[-1].lower(): name for name in RELATIONS}

SOURCES = ("cn100k", "twc", "aloof")


@dataclass(frozen=True)
class RawEdge:
    head: str
    relation: str
    tail: str
    source: str
    dataset: str | None = None
    weight: float | None = None
    license: str | None = None
    surface_text: str | None = None
    head_sense: str | None = None    # ConceptNet part of speech of the head ('n', 'v', 'a', ...)
    tail_sense: str | None = None


def relation_uri(name: str) -> str | None:
    """'UsedFor', 'usedfor', '/r/UsedFor' -> '/r/UsedFor'; None for a relation ConceptNet lacks."""
    bare = name.removeprefix("/r/")
    canonical = _BY_LOWER.get(bare.split("/")[-1].lower())
    return f"/r/{canonical}" if canonical else None


def relation_name(uri: str) -> str:
    return uri.removeprefix("/r/")


_ARTICLE = re.compile(r"^(a|an|the)\s+")
_NOT_IN_AN_IRI = re.compile(r'[<>"{}|\\^`]')  # crowd-sourced terms carry stray ones ("be_cooked\\")


def _clean_term(text: str) -> str:
    text = _NOT_IN_AN_IRI.sub("", text.strip().lower().replace("_", " "))
    return re.sub(r"[\s/]+", "_", text.strip(" .")).strip("_")


def term_uri(term: str) -> str | None:
    """A term as a file spells it ("a drawer", "cheese_crisp") -> '/c/en/drawer'."""
    text = _clean_term(_ARTICLE.sub("", term.strip().lower()))
    return f"/c/en/{text}" if text else None


def split_concept(uri: str) -> tuple[str, str | None] | None:
    """'/c/en/alarm_clock/n/...' -> ('/c/en/alarm_clock', 'n'); None for other languages."""
    parts = uri.split("/")
    if len(parts) < 4 or parts[1] != "c" or parts[2] != "en" or not parts[3]:
        return None
    sense = parts[4] if len(parts) > 4 and parts[4] else None
    term = _clean_term(parts[3])
    return (f"/c/en/{term}", sense) if term else None


def _read_triples(files: list[str], columns: tuple[str, str, str], source: str,
                  dataset: str | None = None) -> Iterator[RawEdge]:
    """Three-column TSV files; ``columns`` names them ('relation', 'head', 'tail' in file order)."""
    for relative in files:
        with open(data_file(relative), encoding="utf-8") as f:
            for line in f:
                parts = line.rstrip("\n").split("\t")
                if len(parts) != 3:
                    continue
                row = dict(zip(columns, parts))
                rel, head, tail = relation_uri(row["relation"]), term_uri(row["head"]), term_uri(row["tail"])
                if rel and head and tail:
                    yield RawEdge(head, rel, tail, source, dataset=dataset)


def read_cn100k() -> Iterator[RawEdge]:
    files = [f"conceptnet/cn100k/{split}.txt" for split in ("train", "valid", "test")]
    return _read_triples(files, ("relation", "head", "tail"), "cn100k", dataset="/d/conceptnet/4/en")


def read_twc() -> Iterator[RawEdge]:
    files = [f"conceptnet/twc/{split}/conceptnet_subgraph.txt" for split in ("train", "valid")]
    return _read_triples(files, ("head", "relation", "tail"), "twc")


def read_aloof() -> Iterator[RawEdge]:
    path = data_file("conceptnet/aloof/conceptnet56_house_object_edges.tsv")
    with open(path, encoding="utf-8", newline="") as f:
        for row in csv.DictReader(f, delimiter="\t", quoting=csv.QUOTE_NONE):
            start, end = split_concept(row["start"]), split_concept(row["end"])
            rel = relation_uri(row["rel"])
            if not (start and end and rel):
                continue
            try:
                weight = float(row["weight"])
            except ValueError:
                weight = None
            yield RawEdge(start[0], rel, end[0], "aloof", dataset=row["dataset"] or None, weight=weight,
                          license=row["license"] or None, surface_text=row["surface_text"] or None,
                          head_sense=start[1], tail_sense=end[1])


READERS = {"cn100k": read_cn100k, "twc": read_twc, "aloof": read_aloof}


def read_sources(sources=SOURCES) -> Iterator[RawEdge]:
    for name in sources:
        yield from READERS[name]()


@dataclass(frozen=True)
class CategoryForms:
    category: str
    label: str
    synonyms: tuple[str, ...]
    fallbacks: tuple[str, ...]


def camel_words(name: str) -> str:
    """'SaltShaker' -> 'salt shaker', 'TVStand' -> 'tv stand', 'CD' -> 'cd'."""
    return " ".join(re.findall(r"[A-Z]+(?=[A-Z][a-z]|$)|[A-Z]?[a-z]+|\d+", name)).lower()


def read_categories() -> list[CategoryForms]:
    """Every AI2-THOR object type, with the words that name it.

    Types come from the scene data's type summary; their synonyms and head-noun fallbacks from
    the alias table. A type the alias table lacks (Floor, SinkBasin) is named by its own words.
    """
    import json

    summary = json.loads(data_file("ai2thor/ithor_object_types_summary.json").read_text())
    aliases = {}
    with open(data_file("conceptnet/thor_type_aliases.tsv"), encoding="utf-8", newline="") as f:
        for row in csv.DictReader(f, delimiter="\t"):
            forms = [x.strip() for x in row["exact_or_synonym_forms"].split("|") if x.strip()]
            fallbacks = [x.strip() for x in (row["head_noun_fallback_forms"] or "").split("|") if x.strip()]
            aliases[row["thor_type"]] = (forms, fallbacks)
    categories = []
    for name in sorted(set(summary["types"]) | set(aliases)):
        forms, fallbacks = aliases.get(name, ([camel_words(name)], []))
        categories.append(CategoryForms(name, forms[0], tuple(forms[1:]), tuple(fallbacks)))
    return categories
