"""When a question cannot be read: which words were not understood, and the closest reading.

The words are those the refusal names (a word the program would leave out, a phrase that names no
object) or, where the model was only unsure, the words it never saw in training. The closest
reading puts, in place of each such word, the object names nearest to it in spelling (trigram
similarity over the categories' names and synonyms); each candidate is read by the same model and
checked the same way, and the first that reads is offered. A word is never just left out: the
model reads almost any fragment ("up the cups"), which would be no reading of the question.
"""

from __future__ import annotations

import re

from keqa.errors import BadInput

NEAREST = 3            # object names tried in place of a word
MIN_SIMILARITY = 0.3   # below this a name is no neighbour of the word in spelling


def not_understood(synth, question: str, err: BadInput) -> list[str]:
    words = getattr(err, "words", None)
    if words:
        return list(words)
    from keqa.synth.actions import tokenize

    vocab = synth.checkpoint.vocab.ids
    return list(dict.fromkeys(w for w in tokenize(question) if w.isalpha() and w.lower() not in vocab))


def _neighbours(conn, word: str) -> list[str]:
    """The object names nearest to ``word`` in spelling, in its number ("remotes" -> "remote controls")."""
    rows = conn.execute(
        """SELECT f.form, similarity(f.form, n.norm) FROM keqa.category_forms f,
                  keqa.normalize_phrase(%s) AS n(norm)
            WHERE f.kind <> 'fallback' AND similarity(f.form, n.norm) >= %s
            ORDER BY 2 DESC, f.form LIMIT %s""", (word, MIN_SIMILARITY, NEAREST)).fetchall()
    plural = word.lower().endswith("s") and not word.lower().endswith("ss")
    if not plural:
        return [form for form, _ in rows]
    from keqa.dataset.render import Renderer

    return [Renderer(None, {}).plural(form) for form, _ in rows]


def _replace(question: str, word: str, by: str) -> str:
    out = re.sub(rf"(?<![A-Za-z]){re.escape(word)}(?![A-Za-z])", by, question, count=1)
    return re.sub(r"\s{2,}", " ", out).strip()


def candidates(conn, question: str, words: list[str]) -> list[str]:
    """Readings of the question with each word not understood replaced by a neighbour, nearest first."""
    out = [question]
    for word in words:
        out = [_replace(q, word, by) for q in out for by in _neighbours(conn, word)]
    return [q for q in dict.fromkeys(out) if q != question][:16]


def did_you_mean(conn, synth, question: str, err: BadInput) -> BadInput:
    """``err`` with the words not understood and, where one reads, the closest reading."""
    from keqa.synth.synthesizer import check_words

    words = not_understood(synth, question, err)
    if not words:
        return err
    found = None
    options = candidates(conn, question, words)
    for candidate, result in zip(options, synth.programs(options)):
        if isinstance(result, BadInput):
            continue
        try:
            check_words(conn, result.answer_sql)
        except BadInput:
            continue
        found = candidate
        break
    message = err.message
    if not getattr(err, "words", None):
        message += "; words keqa does not know: " + ", ".join(repr(w) for w in words)
    if found is None:
        out = BadInput(message, hint=err.hint)
    else:
        out = BadInput(f'{message}; did you mean: {found}', hint=err.hint)
    out.words = words
    out.reading = found
    return out
