"""Questions to programs with a trained model: what ``keqa ask`` and ``keqa eval`` call.

Our model (``pointer``) gives both programs, compiled from the grammar's actions it decoded; the
paper's baseline (``baseline``) writes the answer program token by token and has no plan program.
Either way a program is handed on only after the safe executor's check accepts it. A question the
model reads with too little confidence, that has a word its program does not read (keqa.synth.words),
or whose copied words name nothing keqa knows, is refused with a reason instead of answered with a guess.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import torch

from keqa.errors import BadInput, KeqaError
from keqa.synth import executor
from keqa.synth.actions import compile_programs, tokenize
from keqa.synth.pointer import beam_decode
from keqa.synth.seq2seq import sql_text
from keqa.synth.train import Checkpoint, batch_words, checkpoint_path, load
from keqa.synth.words import unread_words

MIN_CONFIDENCE = 0.5     # below this at any step, the model's reading is a guess
BEAM = 1                 # beam width of our model's grammar-guided search (1: greedy)
MAX_QUESTION_WORDS = 80  # the longest generated question has 77 tokens
BATCH = 256


@dataclass
class Programs:
    answer_sql: str
    plan_sql: str | None
    confidence: float = 1.0


class Synthesizer:
    def __init__(self, checkpoint: Checkpoint, path: Path | None = None, beam: int = BEAM):
        self.checkpoint = checkpoint
        self.path = path
        self.beam = beam
        self.kind = checkpoint.kind
        torch.set_num_threads(max(1, min(2, torch.get_num_threads())))

    @classmethod
    def load(cls, kind: str = "pointer", path: Path | None = None, beam: int = BEAM) -> "Synthesizer":
        path = path or checkpoint_path(kind)
        return cls(load(path), path, beam)

    def programs(self, questions: list[str]) -> list[Programs | BadInput]:
        """Per question its programs, or the error that says why there are none."""
        out: list[Programs | BadInput] = []
        for i in range(0, len(questions), BATCH):
            out.extend(self._batch(questions[i:i + BATCH]))
        return out

    def one(self, question: str) -> Programs:
        result = self.programs([question])[0]
        if isinstance(result, BadInput):
            raise result
        return result

    def _batch(self, questions: list[str]) -> list[Programs | BadInput]:
        results: list[Programs | BadInput | None] = [None] * len(questions)
        live = []
        for i, q in enumerate(questions):
            words = tokenize(q)
            if not any(w.isalnum() for w in words):
                results[i] = BadInput("the question has no words", hint='ask e.g. "How many apples are there?"')
            elif len(words) > MAX_QUESTION_WORDS:
                results[i] = BadInput(f"the question is too long ({len(words)} words; at most {MAX_QUESTION_WORDS})")
            else:
                live.append(i)
        if not live:
            return results
        ck = self.checkpoint
        words, lengths = batch_words(ck.vocab, [questions[i] for i in live])
        if self.kind == "pointer":
            decoded = (ck.model.decode(words, lengths) if self.beam == 1
                       else beam_decode(ck.model, words, lengths, self.beam))
            for i, d in zip(live, decoded):
                results[i] = self._pointer_programs(questions[i], d)
        else:
            for i, ids in zip(live, ck.model.decode(words, lengths)):
                results[i] = self._checked(sql_text([ck.target_vocab.words[t] for t in ids]), None, 1.0)
        return results

    def _pointer_programs(self, question: str, decoded) -> Programs | BadInput:
        if decoded is None:
            return BadInput("keqa could not turn the question into a program (no complete program came out)")
        if decoded.confidence < MIN_CONFIDENCE:
            return BadInput("keqa could not turn the question into a program with confidence "
                            f"({decoded.confidence:.2f} at its least sure step)",
                            hint="ask it the way the K-EQA questions are asked, e.g. "
                                 '"How many objects used to cut food are near the sink?"')
        tokens = tokenize(question)
        unread = unread_words(tokens, decoded.spans)
        if unread:
            words = ", ".join(repr(w) for w in unread)
            err = BadInput(f"keqa could not read the word{'s' if len(unread) > 1 else ''} {words} of the question",
                           hint="its program would leave them out; name objects as AI2-THOR does and ask it the "
                                'way the K-EQA questions are asked, e.g. "How many knives are near the sink?"')
            err.words = unread    # what keqa.kg.suggest offers readings for
            return err
        answer_sql, plan_sql = compile_programs(decoded, tokens)
        return self._checked(answer_sql, plan_sql, decoded.confidence)

    @staticmethod
    def _checked(answer_sql: str, plan_sql: str | None, confidence: float) -> Programs | BadInput:
        try:
            executor.check(answer_sql)
            if plan_sql is not None:
                executor.check(plan_sql)
        except BadInput as err:
            return err
        return Programs(answer_sql, plan_sql, confidence)


# The phrases a program quotes: an object category's words, a knowledge look-up's phrase.
NAMED = re.compile(r"keqa\.objects_named\('((?:[^']|'')*)'\)")
KNOWLEDGE_LOOKUP = re.compile(r"keqa\.objects_with\('[A-Za-z]+', '((?:[^']|'')*)', \d+\)")


def check_words(conn, answer_sql: str) -> None:
    """An unknown word is an error, not an answer of zero: every object the program names must name
    object categories, every knowledge phrase an entity of the knowledge graph (by words or meaning)."""
    from keqa.kg import meaning

    meaning.prepare(conn, answer_sql)
    for pattern, test, what in ((NAMED, "EXISTS (SELECT FROM keqa.phrase_categories(%s))", "no object called"),
                                (KNOWLEDGE_LOOKUP, "keqa.word_to_knowledge_graph_entity(%s) IS NOT NULL",
                                 "nothing in its knowledge graph for")):
        for phrase in dict.fromkeys(m.replace("''", "'") for m in pattern.findall(answer_sql)):
            if not conn.execute(f"SELECT {test}", (phrase,)).fetchone()[0]:
                err = BadInput(f"keqa knows {what} {phrase!r}",
                               hint="name the objects as AI2-THOR does (keqa kg link PHRASE shows what a phrase links to)")
                err.words = [phrase]
                raise err


def read(synth: Synthesizer, question: str, connection) -> Programs:
    """The programs of a question whose words all name something; or BadInput that says which words
    were not understood and, where one reads, the closest reading (keqa.kg.suggest). The question is
    read before the database (``connection()``, a connection as a context) is asked anything."""
    from keqa.kg.suggest import did_you_mean

    try:
        programs = synth.one(question)
    except BadInput as err:
        try:
            with connection() as conn:
                suggested = did_you_mean(conn, synth, question, err)
        except KeqaError:       # no database to find a reading in: the refusal as it is
            raise err from None
        raise suggested from None
    with connection() as conn:
        try:
            check_words(conn, programs.answer_sql)
        except BadInput as err:
            raise did_you_mean(conn, synth, question, err) from None
    return programs
