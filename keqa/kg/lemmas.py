"""The irregular inflections keqa.irregular_forms() holds, as the rule makes them from the graph:
lemminflect's noun and verb inflections of every word of the phrases keqa links (kept clauses, their
entities' labels, the categories' names and entities), keeping a form that is no base form
itself ("left" is one: it means itself) and whose english_stem differs from its lemma's (a regular
form has its lemma's stem already). ``python -m keqa.kg.lemmas`` prints them as sql/linking.sql writes them; a test checks that
the two agree."""

from __future__ import annotations

import re


def _is_lemma(word: str) -> bool:
    """Whether the word is a base form itself ("left", "cleaner"): then it means itself."""
    from lemminflect import getAllLemmas

    return any(word in lemmas for lemmas in getAllLemmas(word).values())


def irregular_forms(conn) -> dict[str, str]:
    from lemminflect import getAllInflections

    texts = conn.execute("""
        SELECT e.label FROM keqa.kg_entities e
         WHERE e.entity IN (SELECT entity FROM keqa.kg_curated_clauses UNION SELECT entity FROM keqa.category_entities)
        UNION SELECT phrase FROM keqa.kg_curated_clauses WHERE phrase IS NOT NULL
        UNION SELECT proposed_phrase FROM keqa.kg_curated_clauses
        UNION SELECT form FROM keqa.category_forms""").fetchall()
    words = {w for (t,) in texts for w in re.findall(r"[a-z]+", t.lower())}
    pairs = {(form, word) for word in sorted(words) for tag, forms in getAllInflections(word).items()
             if tag[:2] in ("NN", "VB") for form in forms
             if form != word and re.fullmatch("[a-z]+", form) and not _is_lemma(form)}
    stems = dict(conn.execute("SELECT w, coalesce((ts_lexize('english_stem', w))[1], w) FROM unnest(%s::text[]) w",
                              (sorted({x for p in pairs for x in p}),)).fetchall())
    return dict(sorted((f, lemma) for f, lemma in pairs if stems[f] != stems[lemma]))


if __name__ == "__main__":
    import json

    from keqa.db import connect

    with connect() as conn:
        print(json.dumps(irregular_forms(conn), indent=1))
