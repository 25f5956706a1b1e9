"""``keqa dataset generate``: K-EQA questions for the rooms in the database.

1. Pools of syntax trees per room type and question type (keqa.dataset.sample), seeded.
2. Every room evaluates ~300 trees of each type of its room type's pools with the independent
   evaluator: the candidate pool the paper describes.
3. Balancing chooses 10 questions per room, every tree asked equally often with each of its
   answers (keqa.dataset.balance).
4. Each chosen question is rendered in words, given its answer and plan programs, and its answer
   program is run on PostgreSQL; any disagreement with the evaluator stops the generation.
5. The questions replace the subset's questions of those rooms in keqa.dataset_questions (one
   transaction) and are written to a JSONL file.

Every random choice is seeded from (seed, subset, room): the same seed gives the same dataset,
byte for byte, with any number of workers.
"""

from __future__ import annotations

import json
import multiprocessing
import os
import random
import time
from dataclasses import dataclass, field
from pathlib import Path

from tqdm import tqdm

from keqa.dataset import balance, programs
from keqa.dataset.evaluate import Evaluator, RoomGraph
from keqa.dataset.grammar import load_grammar
from keqa.dataset.knowledge import load_knowledge
from keqa.dataset.render import Renderer, article_signature
from keqa.dataset.rooms import ROOM_TYPES, load_rooms, room_ids, room_type_vocabularies
from keqa.dataset.sample import TreeSampler
from keqa.dataset.trees import (QUESTION_TYPES, SUBSETS, Knowledge, Question, answer_class, language_features,
                                subtag, tag)
from keqa.db import connect, database_url
from keqa.errors import BadInput, KeqaError

QUESTIONS_PER_ROOM = 10
POOL_SIZE = 1500          # trees per room type and question type
CANDIDATES_PER_TYPE = 300  # trees each room evaluates per question type (the paper's pool size)
ROOMS_PER_TASK = 50
SHIFT_ROUNDS = 4           # balancing passes over the two splits to agree on a mix of language features
SHIFT_POINTS = 1.0         # the largest difference of a feature's share (points) the passes stop at


@dataclass
class Report:
    subset: str
    rooms: int = 0
    questions: int = 0
    candidates: int = 0
    sql_checked: int = 0
    out: Path | None = None
    seconds: dict = field(default_factory=dict)
    balanced_by: dict = field(default_factory=dict)   # split -> 'tree' or 'subtag'


@dataclass
class Context:
    """What every worker needs, built once from the database."""

    subset: str
    seed: int
    labels: dict[str, str]
    knowledge: dict
    trees: list[Question]
    pools: dict[str, dict[str, list[int]]]          # room type -> question type -> tree ids


def _linkable(conn, renderer: Renderer) -> set[str]:
    """Categories whose singular and plural words link back to them (programs quote those words)."""
    cats = sorted(renderer.labels)
    words = [(c, renderer.noun(c, plural)[1]) for c in cats for plural in (False, True)]
    back = conn.execute("SELECT c, keqa.word_to_scene_object_category(w) FROM unnest(%s::text[], %s::text[]) u(c, w)",
                        ([c for c, _ in words], [w for _, w in words])).fetchall()
    bad = {c for c, got in back if got != c}
    return set(cats) - bad


def build_context(conn, subset: str, seed: int) -> Context:
    grammar = load_grammar()
    labels = dict(conn.execute("SELECT category, label FROM keqa.object_categories"))
    kb = load_knowledge(conn, grammar)
    vocabularies = room_type_vocabularies(conn, _linkable(conn, Renderer(grammar, labels)))
    trees: list[Question] = []
    pools: dict[str, dict[str, list[int]]] = {}
    for room_type in ROOM_TYPES:
        vocabulary = vocabularies[room_type]
        sampler = TreeSampler(vocabulary, kb.clauses_for(frozenset(vocabulary.categories)), subset)
        pools[room_type] = {}
        for qtype in QUESTION_TYPES:
            pool = sampler.pool(f"{seed}/{subset}/{room_type}/{qtype}", qtype, POOL_SIZE)
            pools[room_type][qtype] = list(range(len(trees), len(trees) + len(pool)))
            trees.extend(pool)
    used = {f.head for q in trees for f in q.filters() if isinstance(f.head, Knowledge)}
    return Context(subset, seed, labels, {k: kb.categories[k] for k in used}, trees, pools)


def _valid(q: Question, answer, room: RoomGraph) -> bool:
    """An answer of the paper's ranges, to a question a person would ask in this room: a relation
    to an object the room does not hold only in Counting, where "none" answers it as a person would.
    Not in Existence either: such a target always reads "a X" and always answers "no", so the article
    alone would tell the answer (bench/bench_blind.py)."""
    if q.qtype != "counting" and any(room.count(f.target) == 0 for f in q.filters() if f.target):
        return False
    if q.qtype == "counting":
        return answer <= 4
    if q.qtype == "enumerating":
        return 1 <= sum(n for _, n in answer) <= 4
    return True


# -- work done in each worker -------------------------------------------------------------------

_context: Context | None = None


def _init_worker(context: Context, url: str | None) -> None:
    """A worker's context; a spawned worker connects to the caller's database by its URL (in this
    process, url None: the caller's own setting stands, and is left as it was)."""
    global _context
    _context = context
    if url is not None:
        os.environ["KEQA_DATABASE_URL"] = url


def _candidates(room_batch: list[str]) -> list[tuple[str, str, str, dict[int, tuple[str, str]]]]:
    """(room, split, room type, {tree id: (answer class, article signature)}) for the trees each
    room evaluates."""
    ctx = _context
    evaluator = Evaluator(ctx.knowledge)
    with connect() as conn:
        rooms = load_rooms(conn, room_batch)
    out = []
    for room in rooms:
        rng = random.Random(f"{ctx.seed}/{ctx.subset}/{room.room_id}")
        found: dict[int, tuple[str, str]] = {}
        counts = room.counts()
        for qtype in QUESTION_TYPES:
            pool = ctx.pools[room.room_type][qtype]
            for tree in rng.sample(pool, min(CANDIDATES_PER_TYPE, len(pool))):
                q = ctx.trees[tree]
                answer = evaluator.answer(q, room)
                if _valid(q, answer, room):
                    found[tree] = (answer_class(q, answer), article_signature(q, counts))
        out.append((room.room_id, room.split, room.room_type, found))
    return out


def _answer_json(q: Question, answer):
    if q.qtype == "enumerating":
        return [{"category": c, "count": n} for c, n in answer]
    return answer


def _questions(batch: list[tuple[str, list[int]]]) -> list[dict]:
    """The chosen questions of a batch of rooms, rendered, programmed and checked on PostgreSQL."""
    ctx = _context
    grammar = load_grammar()
    renderer = Renderer(grammar, ctx.labels)
    evaluator = Evaluator(ctx.knowledge)
    rows = []
    with connect() as conn:
        rooms = {r.room_id: r for r in load_rooms(conn, [room for room, _ in batch])}
        for room_id, trees in batch:
            room: RoomGraph = rooms[room_id]
            conn.execute("SELECT set_config('keqa.room', %s, false)", (room_id,))
            # Each question's words are seeded by its rank among the room's trees (by key); the
            # questions are numbered in a seeded random order, so that the first of each room (what
            # the paper reports) is of any type, not the alphabetically first.
            ranked = sorted(trees, key=lambda t: ctx.trees[t].key())
            order = list(range(len(ranked)))
            random.Random(f"{ctx.seed}/{ctx.subset}/{room_id}/order").shuffle(order)
            for k, rank in enumerate(order):
                q = ctx.trees[ranked[rank]]
                qid = f"{ctx.subset}-{room_id}-{k:02d}"
                words_seed = f"{ctx.seed}/{ctx.subset}-{room_id}-{rank:02d}"
                text, words = renderer.question(q, random.Random(words_seed), room.counts())
                answer = evaluator.answer(q, room)
                answer_sql = programs.answer_sql(q, words)
                got = conn.execute(answer_sql).fetchone()[0]
                if got != _answer_json(q, answer):
                    raise KeqaError(f"question {qid} ({text!r}): its answer program says {got!r}, the evaluator "
                                    f"says {_answer_json(q, answer)!r}", hint=answer_sql)
                rows.append({
                    "id": qid, "subset": ctx.subset, "split": room.split, "room": room_id, "type": q.qtype,
                    "tag": tag(q, answer), "subtag": subtag(q, answer), "question": text,
                    "answer_sql": answer_sql, "plan_sql": programs.plan_sql(q, words),
                    "answer": _answer_json(q, answer), "answer_text": renderer.answer_text(q, answer)})
    return rows


# -- the parent ---------------------------------------------------------------------------------

def _balance(context: Context, part: list[tuple[str, str, dict[int, tuple[str, str]]]], seed: str,
             mix: dict[str, dict[str, float]]):
    """Balance per (tree, article signature), its copies shared out over language features by
    ``mix``; where the rooms are too few for that, per (sub-tag signature, article signature), and
    on fewer still per sub-tag signature (the paper's unit)."""
    tree_groups = {i: room_type for room_type, pools in context.pools.items()
                   for ids in pools.values() for i in ids}
    room_groups = [room_type for _, room_type, _ in part]

    def by(unit_key):
        """The rooms' candidates with units numbered by ``unit_key(tree, articles)``, and a tree of each unit."""
        units: dict = {}
        tree_of: dict[int, int] = {}
        candidates = []
        for _, _, c in part:
            candidates.append([])
            for tree, (cls, articles) in sorted(c.items()):
                unit = units.setdefault(unit_key(tree, articles), len(units))
                tree_of.setdefault(unit, tree)
                candidates[-1].append((unit, cls, tree))
        types = {u: context.trees[t].qtype for u, t in tree_of.items()}
        groups = {u: tree_groups[t] for u, t in tree_of.items()}
        return candidates, types, groups, tree_of

    def subtag(tree):
        return f"{tree_groups[tree]}|{signature(context.trees[tree])}"

    candidates, types, groups, tree_of = by(lambda tree, articles: (tree, articles))
    try:
        return balance.select(candidates, types, groups, room_groups, QUESTIONS_PER_ROOM, seed,
                              {u: balance.features(context.trees[t]) for u, t in tree_of.items()}, mix), "tree"
    except KeqaError:
        pass
    try:
        return balance.select(*by(lambda tree, articles: (subtag(tree), articles))[:3], room_groups,
                              QUESTIONS_PER_ROOM, seed), "subtag"
    except KeqaError:
        pass
    return balance.select(*by(lambda tree, articles: subtag(tree))[:3], room_groups, QUESTIONS_PER_ROOM, seed), "subtag"


def signature(q: Question) -> str:
    """A sub-tag without its answer: type, comparator, filters per group, language features."""
    sizes = "_".join(str(len(g.filters)) for g in q.groups)
    return f"{q.qtype}|{q.comparator or ''}|{sizes}|{language_features(q)}"


def _map(fn, batches, workers: int, context: Context, url: str, desc: str, progress: bool):
    bar = tqdm(total=sum(len(b) for b in batches), desc=desc, unit=" rooms", disable=not progress)
    results = []
    if workers <= 1:
        _init_worker(context, None)
        for b in batches:
            results.extend(fn(b))
            bar.update(len(b))
    else:
        spawn = multiprocessing.get_context("spawn")
        with spawn.Pool(workers, initializer=_init_worker, initargs=(context, url)) as pool:
            for b, res in zip(batches, pool.imap(fn, batches)):
                results.extend(res)
                bar.update(len(b))
    bar.close()
    return results


def generate(subset: str, rooms: list[str] | None = None, workers: int = 1, seed: int = 0,
             out: Path | None = None, progress: bool = True) -> Report:
    if subset not in SUBSETS:
        raise BadInput(f"unknown subset {subset!r}", hint="keqa (one filter per group) or extension")
    report = Report(subset)
    url = database_url()
    t0 = time.perf_counter()
    with connect(url) as conn:
        ids = room_ids(conn, rooms)
        context = build_context(conn, subset, seed)
    report.rooms = len(ids)
    report.seconds["pools"] = time.perf_counter() - t0

    t = time.perf_counter()
    batches = [ids[i:i + ROOMS_PER_TASK] for i in range(0, len(ids), ROOMS_PER_TASK)]
    found = _map(_candidates, batches, workers, context, url, f"{subset}: candidate questions", progress)
    report.candidates = sum(len(c) for *_, c in found)
    report.seconds["candidates"] = time.perf_counter() - t

    t = time.perf_counter()
    chosen: dict[str, list[int]] = {}
    # No split shift: each split's copies are shared out over the language features by a mix. The
    # test split (fewer rooms: less freedom) starts at the grammar's own mix, the train split takes
    # the mix the test split got; where the train split cannot follow (too few units of a kind),
    # the test split takes the train split's mix, and so on until they agree.
    parts = {split: [(room, room_type, c) for room, s, room_type, c in found if s == split]
             for split in ("test", "train")}
    mix = balance.mix_of((room_type, context.trees[i]) for room_type, pools in context.pools.items()
                         for ids in pools.values() for i in ids)
    got: dict[str, dict] = {}
    for _ in range(SHIFT_ROUNDS):
        for split, part in parts.items():
            if part:
                picks, report.balanced_by[split] = _balance(context, part, f"{seed}/{subset}/{split}", mix)
                mix = balance.mix_of((room_type, context.trees[i])
                                     for (_, room_type, _), trees in zip(part, picks) for i in trees)
                got[split] = (dict(zip((room for room, _, _ in part), picks)), mix)
        if len(got) < 2 or "subtag" in report.balanced_by.values() or \
                balance.shift(got["test"][1], got["train"][1]) <= SHIFT_POINTS:
            break   # (balanced per sub-tag, too few rooms for trees, the features are not shared out)
    for picks, _ in got.values():
        chosen.update(picks)
    report.seconds["balance"] = time.perf_counter() - t

    t = time.perf_counter()
    work = [(room, chosen[room]) for room in ids if chosen.get(room)]
    batches = [work[i:i + ROOMS_PER_TASK] for i in range(0, len(work), ROOMS_PER_TASK)]
    rows = _map(_questions, batches, workers, context, url, f"{subset}: questions checked on PostgreSQL", progress)
    report.questions = report.sql_checked = len(rows)
    report.seconds["questions"] = time.perf_counter() - t

    t = time.perf_counter()
    report.out = store(rows, subset, ids, out)
    report.seconds["store"] = time.perf_counter() - t
    report.seconds["total"] = time.perf_counter() - t0
    return report


def default_output(subset: str) -> Path:
    from keqa.paths import keqa_home

    return keqa_home() / "datasets" / f"{subset}.jsonl"


JSONL_FIELDS = ("id", "subset", "split", "room", "type", "tag", "subtag", "question", "answer_sql", "plan_sql",
                "answer", "answer_text")


def store(rows: list[dict], subset: str, rooms: list[str], out: Path | None) -> Path:
    """Replace the subset's questions of these rooms, in one transaction; write the JSONL file."""
    with connect() as conn:
        conn.execute("DELETE FROM keqa.dataset_questions WHERE subset = %s AND room_id = ANY(%s)", (subset, rooms))
        with conn.cursor().copy("""COPY keqa.dataset_questions (room_id, question_id, subset, split, qtype, tag,
                subtag, question, answer_sql, plan_sql, answer, answer_text) FROM STDIN""") as copy:
            for r in rows:
                copy.write_row((r["room"], r["id"], r["subset"], r["split"], r["type"], r["tag"], r["subtag"],
                                r["question"], r["answer_sql"], r["plan_sql"], json.dumps(r["answer"]),
                                r["answer_text"]))
    path = Path(out) if out else default_output(subset)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    with open(tmp, "w", encoding="utf-8") as f:
        for r in rows:
            f.write(json.dumps({k: r[k] for k in JSONL_FIELDS}, ensure_ascii=False) + "\n")
    tmp.replace(path)
    return path
