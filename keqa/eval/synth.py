"""``keqa eval synth``: program synthesis and the baselines that need no exploration, answered
on the ground-truth scene graphs of a split's rooms.

Per question type, for our model (``pointer``) and the paper's attention LSTM (``baseline``):
exact match (the answer program is the dataset's, character for character), execution (the
program passes the safe executor's check and runs), and answer accuracy (what it returns is the
stored answer). Beside them the paper's baselines: Priori (always the train split's most frequent
answer of the type), Blindfold (a seq2seq from the question straight to the answer's words) and
without knowledge graph (our model's programs with every knowledge look-up replaced by naming
the phrase as an object category: what the scene graph alone can answer). Two populations, as the
paper: the first question of every room, and all of them.
"""

from __future__ import annotations

import json
from collections import Counter, defaultdict

from tqdm import tqdm

from keqa.answer import same
from keqa.dataset.trees import QUESTION_TYPES
from keqa.errors import BadInput, KeqaError
from keqa.synth import executor
from keqa.synth.synthesizer import BEAM, KNOWLEDGE_LOOKUP, Synthesizer
from keqa.synth.train import batch_words, load_examples

PROGRAM_MODELS = ("pointer", "baseline")


def without_knowledge(answer_sql: str) -> str:
    """The program with its knowledge look-ups replaced by the scene graph's category names."""
    return KNOWLEDGE_LOOKUP.sub(r"keqa.objects_named('\1')", answer_sql)


def _answer(conn, sql: str, room: str):
    try:
        return True, executor.run_answer(conn, sql, room)
    except KeqaError:
        return False, None


def _scores(hits: dict[str, list[bool]]) -> dict[str, float]:
    out = {t: round(100 * sum(v) / len(v), 1) for t, v in hits.items() if v}
    every = [x for v in hits.values() for x in v]
    out["all"] = round(100 * sum(every) / len(every), 1) if every else 0.0
    return out


def evaluate(conn, subset: str, split: str = "test", progress: bool = True) -> dict:
    if subset not in ("keqa", "extension"):
        raise BadInput(f"unknown subset {subset!r}", hint="keqa or extension")
    if split not in ("train", "test"):
        raise BadInput(f"unknown split {split!r}", hint="train or test")
    examples = load_examples(conn, split, (subset,))
    if not examples:
        raise BadInput(f"the database has no {subset} {split} questions", hint="run `keqa dataset generate` first")
    first = {e.question_id for e in load_examples(conn, split, (subset,), first_per_room=True)}
    questions = [e.question for e in examples]

    # per method, per question: was it answered right (and for program models, EM and execution)
    right: dict[str, list[bool]] = {}
    exact: dict[str, list[bool]] = {}
    runs: dict[str, list[bool]] = {}
    for kind in PROGRAM_MODELS:
        synth = Synthesizer.load(kind)
        programs = synth.programs(questions)
        ok_exact, ok_run, ok_answer, no_kg = [], [], [], []
        for e, p in tqdm(list(zip(examples, programs)), desc=f"{subset}: {kind} programs on PostgreSQL",
                         unit=" questions", disable=not progress):
            if isinstance(p, BadInput):     # refused: wrong on every count
                for values in (ok_exact, ok_run, ok_answer) + ((no_kg,) if kind == "pointer" else ()):
                    values.append(False)
                continue
            ok_exact.append(p.answer_sql == e.answer_sql)
            ran, value = _answer(conn, p.answer_sql, e.room)
            ok_run.append(ran)
            ok_answer.append(ran and same(value, e.answer))
            if kind == "pointer":
                ran, value = _answer(conn, without_knowledge(p.answer_sql), e.room)
                no_kg.append(ran and same(value, e.answer))
        exact[kind], runs[kind], right[kind] = ok_exact, ok_run, ok_answer
        if kind == "pointer":
            right["without_kg"] = no_kg

    prior = priori_answers(conn, subset)
    right["priori"] = [same(prior.get(e.qtype), e.answer) for e in examples]
    said = blindfold_says(questions)
    right["blindfold"] = [s == e.answer_text.lower() for s, e in zip(said, examples)]

    def by_type(values: list[bool], only_first: bool) -> dict[str, float]:
        hits = defaultdict(list)
        for e, v in zip(examples, values):
            if not only_first or e.question_id in first:
                hits[e.qtype].append(v)
        return _scores({t: hits[t] for t in QUESTION_TYPES})

    report = {"subset": subset, "split": split, "questions": len(examples), "rooms": len(first)}
    for population, only_first in (("first_per_room", True), ("all", False)):
        report[population] = {
            "answer_accuracy": {m: by_type(v, only_first) for m, v in right.items()},
            "exact_match": {m: by_type(v, only_first) for m, v in exact.items()},
            "execution": {m: by_type(v, only_first) for m, v in runs.items()},
        }
    return report


def priori_answers(conn, subset: str) -> dict[str, object]:
    """Priori's answer of each question type: the train split's most frequent one."""
    return {qtype: json.loads(answers.most_common(1)[0][0]) for qtype, answers in _train_answers(conn, subset).items()}


def blindfold_says(questions: list[str]) -> list[str]:
    """Blindfold's answer of each question: the answer's words from the question's, nothing seen."""
    blind = Synthesizer.load("blindfold").checkpoint
    said = []
    for i in range(0, len(questions), 256):
        words, lengths = batch_words(blind.vocab, questions[i:i + 256])
        said += [" ".join(blind.target_vocab.words[t] for t in ids) for ids in blind.model.decode(words, lengths)]
    return said


def _train_answers(conn, subset: str) -> dict[str, Counter]:
    out: dict[str, Counter] = defaultdict(Counter)
    for qtype, answer, n in conn.execute(
            "SELECT qtype, answer::text, count(*) FROM keqa.dataset_questions "
            "WHERE subset = %s AND split = 'train' GROUP BY 1, 2 ORDER BY 1, 2", (subset,)):
        out[qtype][json.dumps(json.loads(answer), sort_keys=True)] = n
    return out


ROBUSTNESS_FIELDS = ("room", "type", "paraphrase", "answer")


def read_robustness_set(path) -> list[dict]:
    """The rows of a robustness set's JSONL, or BadInput naming the file and line that is not one."""
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise BadInput(f"cannot read {path}: {getattr(err, 'strerror', None) or err}") from None
    rows = []
    for number, line in enumerate(text.splitlines(), 1):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
        except json.JSONDecodeError as err:
            raise BadInput(f"{path}:{number} is not JSON ({err.msg})",
                           hint="one JSON object a line: room, subset, type, canonical, paraphrase, answer") from None
        missing = [k for k in ROBUSTNESS_FIELDS if not isinstance(row, dict) or k not in row]
        if missing or row["type"] not in QUESTION_TYPES or not isinstance(row["paraphrase"], str) \
                or not isinstance(row["room"], str):
            raise BadInput(f"{path}:{number} is not a robustness pair"
                           + (f" (no {', '.join(missing)})" if missing else " (a bad type, room or paraphrase)"),
                           hint="one JSON object a line: room, subset, type, canonical, paraphrase, answer")
        rows.append(row)
    if not rows:
        raise BadInput(f"{path} holds no robustness pairs")
    return rows


def paraphrases(conn, path, beam: int | None = None) -> dict:
    """A hand-written robustness set: does each rephrasing get its canonical question's answer (a
    row's ``answer``, what its intended ``program`` gives where it has one)? Refusals (the question
    could not be read) are counted apart from wrong answers."""
    rows = read_robustness_set(path)
    synth = Synthesizer.load("pointer", beam=beam or BEAM)
    said = synth.programs([r["paraphrase"] for r in rows])
    agree: dict[str, list[bool]] = defaultdict(list)
    refused: dict[str, list[bool]] = defaultdict(list)
    misses = []
    for r, p in zip(rows, said):
        ok = False
        if not isinstance(p, BadInput):
            ran, value = _answer(conn, p.answer_sql, r["room"])
            ok = p.answer_sql == r.get("program") or (ran and same(value, r["answer"]))
        agree[r["type"]].append(ok)
        refused[r["type"]].append(isinstance(p, BadInput))
        if not ok:
            misses.append({"paraphrase": r["paraphrase"], "canonical": r.get("canonical"),
                           "program": None if isinstance(p, BadInput) else p.answer_sql,
                           "refused": str(p) if isinstance(p, BadInput) else None})
    return {"questions": len(rows), "agree": _scores({t: agree[t] for t in QUESTION_TYPES}),
            "refused": _scores({t: refused[t] for t in QUESTION_TYPES}), "misses": misses}
