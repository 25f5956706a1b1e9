"""Every word of a question is read, or the question is refused: no word is silently dropped.

The model reads a question as a frame ("How many ... are there near ...?") around the phrases its
program quotes (copied spans). A word that is neither quoted nor a word of a frame nor a function
word was not read at all: "How many zorblax are near the sink?" would be answered as "How many
objects are near the sink?". ``unread_words`` finds such words; the synthesizer refuses the
question with them.

The frames are the question grammar's (keqa/dataset/grammar.toml) and the training paraphrases'
(keqa/synth/paraphrase.toml), so every word the model was taught as frame counts as read. Words that
turn a question's meaning around (not, no, never, ...) count only inside a frame that has them
("not far from"), never on their own.
"""

from __future__ import annotations

import re
import tomllib
from functools import lru_cache
from pathlib import Path

from keqa.synth.actions import tokenize

GRAMMARS = (Path(__file__).parent.parent / "dataset" / "grammar.toml", Path(__file__).parent / "paraphrase.toml")

# The grammar's function words that its templates write through placeholders ({be}, {have}, {can},
# {to}, {x:a}, {np:a}), and the pieces of English contractions (I'm, you'd, there's, we'll, they're).
FUNCTION_WORDS = frozenset("""
a an the is are be was were been being am do does did have has had can could would will should may might
to for of s m d ll re ve
i me my you your we us our one it its they them their there here this that these those
""".split())

# Words people wrap a question in that neither grammar writes ("Any chance there's ...", "Would you
# say ...", "Point out ...", "List everything ...") and that ask nothing of the room.
DISCOURSE = frozenset("""
chance say point out show everything think guess know wonder please hey ok okay so well just
""".split())

# Words that negate: read only as part of a frame that has them.
NEGATIONS = frozenset("not no never none nothing without except nor neither t".split())

_PLACEHOLDER = re.compile(r"\{[^}]*\}")


def _strings(value):
    if isinstance(value, str):
        yield value
    elif isinstance(value, dict):
        for v in value.values():
            yield from _strings(v)
    elif isinstance(value, list):
        for v in value:
            yield from _strings(v)


@lru_cache(maxsize=1)
def frames() -> tuple[frozenset[str], tuple[tuple[str, ...], ...]]:
    """(the frame words, the frames' literal pieces as word sequences) of both grammars."""
    words, pieces = set(), set()
    for path in GRAMMARS:
        data = tomllib.loads(path.read_text())
        for text in _strings(data):
            for piece in _PLACEHOLDER.split(text):
                tokens = tuple(t.lower() for t in tokenize(piece) if t.isalnum())
                if tokens:
                    pieces.add(tokens)
                    words.update(tokens)
    for word in list(words):
        words.update(_forms(word))
    words.add("loaves")
    return frozenset(words) | DISCOURSE, tuple(sorted(pieces))


def _forms(word: str) -> set[str]:
    """Other forms of a frame word, so that a frame's verb or noun counts in any of its forms:
    "objects" (object), "sit"/"sits" (sitting), "place"/"places" (placed). Over-generating is
    harmless: a form that is no English word never comes up in a question."""
    forms = {word + "s", word + "es"}
    stems = []
    if word.endswith("ing") and len(word) > 5:
        stems.append(word[:-3])
    if word.endswith("ed") and len(word) > 4:
        stems += [word[:-2], word[:-1]]
    for stem in stems:
        if len(stem) > 2 and stem[-1] == stem[-2]:   # sitting -> sitt -> sit
            stems.append(stem[:-1])
    for stem in stems:
        forms.update((stem, stem + "s", stem + "e", stem + "es", stem + "ed", stem + "ing"))
    return forms


def _in_piece(lowered: list[str], i: int, pieces) -> bool:
    """Whether token i lies inside an occurrence of a frame piece."""
    word = lowered[i]
    for piece in pieces:
        if len(piece) < 2 or word not in piece:
            continue
        for k, w in enumerate(piece):
            start = i - k
            if w == word and start >= 0 and tuple(lowered[start:start + len(piece)]) == piece:
                return True
    return False


def unread_words(tokens: list[str], spans: list[tuple[int, int]]) -> list[str]:
    """The words of ``tokens`` that no span (inclusive token positions) quotes, here or where the
    question says the same word again, nor a frame has, nor are function words; in the order of the
    question, each once. (A program quotes words, not places: "near a soap bottle that is a type of
    bottle" reads the last "bottle" whichever of the two a span copies.)"""
    lowered = [t.lower() for t in tokens]
    quoted = {lowered[i] for a, b in spans for i in range(a, b + 1)}
    frame_words, pieces = frames()
    out: dict[str, None] = {}
    for i, word in enumerate(lowered):
        if word in quoted or not word.isalnum():
            continue
        if word in NEGATIONS:
            if _in_piece(lowered, i, pieces):
                continue
        elif word in FUNCTION_WORDS or word in frame_words:
            continue
        out[tokens[i]] = None
    return list(out)
