"""``keqa eval paper``: the paper's tables reproduced, the paper's figures in a column beside ours.

Four evaluations under one name, each recorded and resumable as its own command records it (so a
stopped run goes on where it stopped and a finished one re-scores):

- ``NAME/gt`` and ``NAME/learned``: ``keqa eval explore`` with the full scan and MCTS, on the K-EQA
  and Extension subsets, with ground-truth segmentation and with learned perception;
- ``NAME/agents``: ``keqa eval agents``, 1 to 5 agents (MCTS);
- ``NAME/turns``: ``keqa eval turns``, 10 questions in turn (MCTS).

The ablation (the paper's result table, K-EQA subset, first question of each test room) compares its
rows on the rooms every exploring row has: Priori and Blindfold (nothing seen; keqa.eval.synth's
baselines), without knowledge graph (the full system's memory, every knowledge look-up replaced by
naming the phrase as a category), the full system (MCTS, learned perception), the ground-truth scene
graph (the pointer's programs written from the question, run on the room's ground truth), the full
scan with ground-truth segmentation, the full scan with learned perception, MCTS with ground-truth
segmentation; then the Extension subset with the full system. The exploring rows run the dataset's
programs (which the pointer writes exactly for 100% of K-EQA and 99.7% of Extension test questions:
``keqa eval synth``). Paths are metres; the paper does not state its unit, so the rows compare by
the path over the full scan's with the same perception.
"""

from __future__ import annotations

import csv
import io
import statistics
from collections import defaultdict
from pathlib import Path

from keqa.answer import same
from keqa.dataset.trees import QUESTION_TYPES
from keqa.errors import BadInput, KeqaError
from keqa.eval import agents as agents_eval
from keqa.eval import explore as explore_eval
from keqa.eval import spl as spl_
from keqa.eval import turns as turns_eval
from keqa.eval.explore import _number, path_ratio, wilson

# The paper's figures (PAPER.md): per type, all, path length (its unit unstated).
PAPER_ABLATION = {
    "priori": ((50.0, 20.0, 50.0, 1.72), 30.4, None),
    "blindfold": ((53.0, 19.7, 51.3, 3.5), 31.9, None),
    "without_kg": ((52.4, 22.0, 49.2, 3.6), 31.8, None),
    "full_system": ((58.8, 31.6, 62.0, 12.8), 41.3, 82.7),
    "gt_graph": ((92.8, 89.2, 93.2, 86.0), 90.3, None),
    "full_scan_gt": ((81.6, 63.6, 83.2, 51.6), 70.0, 116.8),
    "full_scan": ((60.8, 34.0, 62.4, 10.8), 42.0, 131.1),
    "planner_gt": ((76.0, 63.2, 81.2, 49.6), 67.5, 78.9),
    "extension": ((58.0, 29.2, 54.4, 6.8), 37.1, 91.8),
}
PAPER_AGENTS = {1: (41.3, 82.7, 1.00), 2: (41.3, 51.1, 1.62), 3: (42.2, 42.4, 1.95), 4: (40.2, 38.1, 2.17),
                5: (40.4, 35.6, 2.32)}
PAPER_TURNS = {1: (41.3, 82.7, 1.00), 2: (41.8, 51.1, 1.62), 3: (42.8, 37.5, 2.21), 4: (42.6, 29.3, 2.82),
               5: (42.4, 23.8, 3.46), 10: (42.7, 12.5, 6.64)}

# Row: its name in the table, and where its episodes are: (evaluation part, policy, subset), or None
# for the rows that explore nothing.
ROWS = {
    "priori": ("Priori (answer prior per type)", None),
    "blindfold": ("Blindfold (question → answer)", None),
    "without_kg": ("without knowledge graph", ("learned", "mcts", "keqa")),
    "full_system": ("full system (MCTS, learned perception)", ("learned", "mcts", "keqa")),
    "gt_graph": ("+ ground-truth scene graph (no exploration)", None),
    "full_scan_gt": ("+ full scan + GT segmentation", ("gt", "full", "keqa")),
    "full_scan": ("+ full scan", ("learned", "full", "keqa")),
    "planner_gt": ("+ GT segmentation (MCTS)", ("gt", "mcts", "keqa")),
    "extension": ("Extension subset, full system", ("learned", "mcts", "extension")),
}
PARTS = ("gt", "learned", "agents", "turns")
TURNS = 10


def part_name(name: str, part: str) -> str:
    return f"{name}/{part}"


def parse_parts(text: str) -> list[str]:
    parts = [p.strip() for p in text.split(",") if p.strip()]
    unknown = [p for p in parts if p not in PARTS]
    if unknown or not parts:
        raise BadInput(f"--parts takes {', '.join(PARTS)} (comma-separated), not {text!r}")
    return parts


def parse_rooms(text: str) -> int | None:
    """``--rooms``: a number of test rooms, or ``all`` (None)."""
    if text.strip().lower() == "all":
        return None
    try:
        n = int(text)
    except ValueError:
        raise BadInput(f"--rooms is a number of test rooms or 'all', not {text!r}") from None
    if n < 1:
        raise BadInput("--rooms is at least 1")
    return n


def run(conn, name: str, rooms: int | None = 100, parts: tuple[str, ...] = PARTS, workers: int | None = None,
        max_steps: int | None = None, seed: int = 0, limit: int | None = None, progress=None) -> int:
    """Record what the tables need and is not recorded yet (at most ``limit`` episodes); how many ran.
    ``progress(line)`` hears of each episode run in this process, and ``progress(None)`` after each part
    (worker processes print their own lines: count again)."""
    n_rooms = rooms if rooms is not None else 10 ** 9
    ran = 0

    def left() -> int | None:
        return None if limit is None else limit - ran

    for part in parts:
        if limit is not None and ran >= limit:
            break
        evaluation = part_name(name, part)
        if part in ("gt", "learned"):
            ran += explore_eval.run(
                conn, evaluation, ["full", "mcts"], n_rooms, ("keqa", "extension"), part, max_steps, seed,
                progress and (lambda done, total, q, p, out, part=part:
                              progress(f"{part} {q[0]} {q[1]} {p}: {explore_eval.episode_line(out)}")),
                left(), workers)
        elif part == "agents":
            ran += agents_eval.run(
                conn, evaluation, n_rooms, agents_eval.SETTINGS, "keqa", "mcts", "gt", max_steps, seed,
                progress and (lambda *episode: progress(f"agents: {agents_eval.line(*episode)}")), left(), workers)
        else:
            ran += turns_eval.run(
                conn, evaluation, n_rooms, TURNS, "keqa", "mcts", "gt", max_steps, seed,
                progress and (lambda *episode: progress(f"turns: {turns_eval.line(*episode)}")), left(), workers)
        if progress is not None:
            progress(None)
    return ran


def expected(conn, rooms: int | None, parts: tuple[str, ...] = PARTS) -> int:
    """How many episodes the tables need on ``rooms`` test rooms (a progress bar's total)."""
    from keqa.eval.memory import test_rooms

    chosen = test_rooms(conn, rooms if rooms is not None else 10 ** 9)
    rows = conn.execute("SELECT subset, count(DISTINCT room_id) FROM keqa.dataset_questions WHERE room_id = ANY(%s) "
                        "GROUP BY subset", (chosen,)).fetchall()
    in_turn = conn.execute(
        """SELECT coalesce(sum(least(n, %s)), 0) FROM (SELECT count(*) AS n FROM keqa.dataset_questions
            WHERE room_id = ANY(%s) AND subset = 'keqa' GROUP BY room_id) c""", (TURNS, chosen)).fetchone()[0]
    conn.commit()
    with_questions = dict(rows)
    total = 0
    for part in parts:
        if part in ("gt", "learned"):
            total += 2 * sum(with_questions.values())
        elif part == "agents":
            total += len(agents_eval.SETTINGS) * with_questions.get("keqa", 0)
        else:
            total += int(in_turn)
    return total


def recorded(conn, name: str, parts: tuple[str, ...] = PARTS) -> int:
    n = conn.execute("SELECT count(*) FROM keqa.episodes WHERE evaluation = ANY(%s)",
                     ([part_name(name, p) for p in parts],)).fetchone()[0]
    conn.commit()
    return n


# ---- scoring ------------------------------------------------------------------------------------

def _episodes(conn, name: str) -> dict[tuple[str, str, str], dict[str, tuple]]:
    """{(part, policy, subset): {room: (qtype, right, path_m, run_id, answer_sql, question answer)}}."""
    rows = conn.execute(
        """SELECT split_part(e.evaluation, '/', -1), e.policy, q.subset, e.room_id, q.qtype, e.answer, q.answer,
                  e.path_m, e.run_id, e.answer_sql
             FROM keqa.episodes e JOIN keqa.dataset_questions q USING (question_id)
            WHERE e.evaluation = ANY(%s) AND e.agents = 1 ORDER BY e.episode_id""",
        ([part_name(name, "gt"), part_name(name, "learned")],)).fetchall()
    conn.commit()
    out: dict = defaultdict(dict)
    for part, policy, subset, room, qtype, answer, truth, path, run_id, sql in rows:
        out[(part, policy, subset)][room] = (qtype, same(answer, truth), path, run_id, sql, truth)
    return out


def _first_questions(conn, rooms: list[str], subset: str) -> dict[str, tuple]:
    """{room: (question, qtype, answer, answer_text)}: the first question of each room (explore's population)."""
    rows = conn.execute(
        """SELECT DISTINCT ON (room_id) room_id, question, qtype, answer, answer_text FROM keqa.dataset_questions
            WHERE room_id = ANY(%s) AND subset = %s ORDER BY room_id, question_id""", (rooms, subset)).fetchall()
    conn.commit()
    return {r[0]: r[1:] for r in rows}


def _row(rights: list[tuple[str, bool]], paths: list[float] | None = None,
         reference: list[float] | None = None, seed: int = 0) -> dict:
    """A row's figures from its (qtype, right) pairs and, where it explores, its paths."""
    by_type = defaultdict(list)
    for qtype, ok in rights:
        by_type[qtype].append(ok)
    right = sum(ok for _, ok in rights)
    out = {"questions": len(rights), "accuracy": 100.0 * right / len(rights) if rights else None,
           "accuracy_ci": list(wilson(right, len(rights))),
           "by_type": {t: 100.0 * sum(v) / len(v) for t, v in by_type.items()},
           "path_m": statistics.fmean(paths) if paths else None, "path_vs_full_scan": None,
           "path_vs_full_scan_ci": [None, None]}
    if paths and reference:
        r = path_ratio(paths, reference, seed)
        out["path_vs_full_scan"], out["path_vs_full_scan_ci"] = r["ratio"], r["ci"]
    return out


def _without_knowledge(conn, episodes: dict[str, tuple], rooms: list[str]) -> list[tuple[str, bool]]:
    from keqa.answer import answer_on
    from keqa.eval.synth import without_knowledge

    out = []
    for room in rooms:
        qtype, _, _, run_id, sql, truth = episodes[room]
        try:
            value = answer_on(conn, without_knowledge(sql), room, "memory", run_id) if run_id is not None else None
            ok = run_id is not None and same(value, truth)
        except KeqaError:
            ok = False
        conn.rollback()
        out.append((qtype, ok))
    return out


def _on_ground_truth(conn, questions: dict[str, tuple], rooms: list[str]) -> list[tuple[str, bool]]:
    """The pointer's programs, written from each question, run on the room's ground-truth scene graph."""
    from keqa.answer import answer_on
    from keqa.synth.synthesizer import Synthesizer

    programs = Synthesizer.load("pointer").programs([questions[r][0] for r in rooms])
    out = []
    for room, p in zip(rooms, programs):
        qtype, truth = questions[room][1], questions[room][2]
        ok = False
        if not isinstance(p, BadInput):
            try:
                ok = same(answer_on(conn, p.answer_sql, room), truth)
            except KeqaError:
                ok = False
            conn.rollback()
        out.append((qtype, ok))
    return out


def _ablation(conn, name: str, seed: int) -> dict:
    """The ablation's rows on the rooms every K-EQA exploring row recorded (rows not recorded left out)."""
    from keqa.eval.synth import blindfold_says, priori_answers

    episodes = _episodes(conn, name)
    exploring = [v[1] for v in ROWS.values() if v[1] is not None and v[1][2] == "keqa" and episodes.get(v[1])]
    rooms = sorted(set.intersection(*(set(episodes[where]) for where in exploring))) if exploring else []
    out = {"rooms": rooms, "rows": {}}
    if not rooms:
        return out
    questions = _first_questions(conn, rooms, "keqa")
    prior = priori_answers(conn, "keqa")
    said = blindfold_says([questions[r][0] for r in rooms])
    asked = defaultdict(set)
    for where in {v[1] for v in ROWS.values() if v[1] is not None}:
        for room, e in episodes.get(where, {}).items():
            asked[room].add(e[4])
    oracle = spl_.shortest(conn, {room: sorted(v) for room, v in asked.items()})

    def explored(where) -> dict:
        """A row that explores: on the K-EQA rooms, or (Extension) on every room it recorded; its path
        against the full scan's with the same perception where that was recorded on the same rooms,
        and its SPL (keqa.eval.spl) on the episodes with an oracle's path."""
        e, ref = episodes[where], episodes.get((where[0], "full", where[2]), {})
        on = rooms if where[2] == "keqa" else sorted(e)
        walked = all(r in ref for r in on)
        row = _row([(e[r][0], e[r][1]) for r in on], [e[r][2] for r in on],
                   [ref[r][2] for r in on] if walked else None, seed)
        best = {r: oracle[(r, e[r][4])] if oracle[(r, e[r][4])] is not None else ref.get(r, (0, 0, None))[2]
                for r in on}
        scored = [r for r in on if best[r] is not None]
        return row | spl_.spl([e[r][1] for r in scored], [e[r][2] for r in scored], [best[r] for r in scored], seed)

    rows = out["rows"]
    rows["priori"] = _row([(questions[r][1], same(prior.get(questions[r][1]), questions[r][2])) for r in rooms])
    rows["blindfold"] = _row([(questions[r][1], s == questions[r][3].lower()) for r, s in zip(rooms, said)])
    for key, (_, where) in ROWS.items():
        if key == "gt_graph":
            rows[key] = _row(_on_ground_truth(conn, questions, rooms))
        elif where is not None and episodes.get(where):
            rows[key] = (_row(_without_knowledge(conn, episodes[where], rooms)) if key == "without_kg"
                         else explored(where))
    return out


def _part_score(module, conn, name: str, part: str, seed: int) -> dict | None:
    try:
        return module.score(conn, part_name(name, part), seed)
    except BadInput:            # nothing recorded for this part (yet)
        return None


def score(conn, name: str, seed: int = 0) -> dict:
    out = {"evaluation": name, "ablation": _ablation(conn, name, seed),
           "agents": _part_score(agents_eval, conn, name, "agents", seed),
           "turns": _part_score(turns_eval, conn, name, "turns", seed)}
    if not out["ablation"]["rows"] and out["agents"] is None and out["turns"] is None:
        raise BadInput(f"no episodes recorded under {name!r}/…", hint="keqa eval paper --name NAME runs them")
    return out


# ---- tables and plots ---------------------------------------------------------------------------

ABLATION_COLUMNS = ("method", "questions", *QUESTION_TYPES, "all", "all 95% CI", "paper all", "path m",
                    "path / full scan (95% CI)", "paper path", "paper path / full scan", "SPL (95% CI)")
AGENTS_COLUMNS = ("agents", "rooms", "accuracy", "95% CI", "paper accuracy", "longest path m", "paper longest path",
                  "speed-up (95% CI)", "paper speed-up")
TURNS_COLUMNS = ("questions in turn", "rooms", "accuracy", "95% CI", "paper accuracy", "path per question m",
                 "paper path per question", "speed-up (95% CI)", "paper speed-up")


def _ci(low, high, digits: int = 1) -> str:
    return "–" if low is None else f"{_number(low, digits)}–{_number(high, digits)}"


def _paper_ratio(key: str) -> float | None:
    reference = {"full_system": "full_scan", "planner_gt": "full_scan_gt", "full_scan": "full_scan",
                 "full_scan_gt": "full_scan_gt"}.get(key)
    if reference is None:
        return None
    return PAPER_ABLATION[key][2] / PAPER_ABLATION[reference][2]


def tables(report: dict) -> dict[str, tuple[tuple[str, ...], list[list[str]]]]:
    """{table: (columns, rows)}: the ablation, multi-agent and multi-turn tables, ours beside the paper's."""
    out = {}
    rows = []
    for key, r in report["ablation"]["rows"].items():
        types, paper_all, paper_path = PAPER_ABLATION[key]
        paper_ratio = _paper_ratio(key)
        ratio = r["path_vs_full_scan"]
        rows.append([ROWS[key][0], str(r["questions"]),
                     *[f"{_number(r['by_type'].get(t))} ({p})" for t, p in zip(QUESTION_TYPES, types)],
                     _number(r["accuracy"]), _ci(*r["accuracy_ci"]), _number(paper_all), _number(r["path_m"], 2),
                     "–" if ratio is None else f"{ratio:.2f} ({_ci(*r['path_vs_full_scan_ci'], 2)})",
                     _number(paper_path), _number(paper_ratio, 2),
                     "–" if r.get("spl") is None else f"{r['spl']:.2f} ({_ci(*r['spl_ci'], 2)})"])
    out["ablation"] = (ABLATION_COLUMNS, rows)
    for key, columns, paper, path_key in (("agents", AGENTS_COLUMNS, PAPER_AGENTS, "longest_path_m"),
                                          ("turns", TURNS_COLUMNS, PAPER_TURNS, "path_per_question_m")):
        if report[key] is None:
            continue
        rows = []
        for n, s in report[key]["settings"].items():
            p = paper.get(int(n), (None, None, None))
            rows.append([str(n), str(s["rooms"]), _number(s["accuracy"]), _ci(*s["accuracy_ci"]), _number(p[0]),
                         _number(s[path_key], 2), _number(p[1]),
                         f"{_number(s['speed_up'], 2)} ({_ci(*s['speed_up_ci'], 2)})", _number(p[2], 2)])
        out[key] = (columns, rows)
    return out


TITLES = {"ablation": "K-EQA test, first question per room: answers % by type (paper's in brackets), path",
          "agents": "Several agents, one memory (MCTS, GT segmentation): longest agent's path",
          "turns": "Questions in turn (MCTS, GT segmentation): mean path per question"}


def markdown(report: dict) -> str:
    parts = []
    for key, (columns, rows) in tables(report).items():
        lines = [f"**{TITLES[key]}**", "", "| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
        lines += ["| " + " | ".join(row) + " |" for row in rows]
        parts.append("\n".join(lines) + "\n")
    return "\n".join(parts)


def csv_text(report: dict) -> str:
    """Every table in one CSV: its name in the first column, then its own columns."""
    out = io.StringIO()
    writer = csv.writer(out)
    for key, (columns, rows) in tables(report).items():
        writer.writerow(("table", *columns))
        writer.writerows([(key, *row) for row in rows])
    return out.getvalue()


def plots(report: dict, folder: Path) -> list[Path]:
    """PNGs: accuracy and path per ablation row; accuracy and speed-up against agents and turns. Their paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    folder.mkdir(parents=True, exist_ok=True)
    written = []
    rows = report["ablation"]["rows"]
    if rows:
        keys = list(rows)
        fig, (left, right) = plt.subplots(1, 2, figsize=(13, 5), gridspec_kw={"width_ratios": [3, 2]})
        x = np.arange(len(keys))
        ours = np.array([rows[k]["accuracy"] for k in keys])
        left.bar(x - 0.2, ours, 0.4, yerr=_error(ours, [rows[k]["accuracy_ci"] for k in keys]), capsize=3,
                 label="keqa (95% Wilson)")
        left.bar(x + 0.2, [PAPER_ABLATION[k][1] for k in keys], 0.4, label="paper", alpha=0.6)
        left.set_xticks(x, [ROWS[k][0] for k in keys], rotation=35, ha="right", fontsize=8)
        left.set_ylabel("answers right (%)")
        left.set_ylim(0, 105)
        left.legend()
        left.set_title(f"accuracy, {rows[keys[0]]['questions']} K-EQA questions")
        walked = [k for k in keys if rows[k]["path_vs_full_scan"] is not None]
        xs = np.arange(len(walked))
        ratio = np.array([rows[k]["path_vs_full_scan"] for k in walked])
        right.bar(xs - 0.2, ratio, 0.4, yerr=_error(ratio, [rows[k]["path_vs_full_scan_ci"] for k in walked]),
                  capsize=3, label="keqa (95% bootstrap)")
        right.bar(xs + 0.2, [_paper_ratio(k) or np.nan for k in walked], 0.4, label="paper", alpha=0.6)
        right.set_xticks(xs, [ROWS[k][0] for k in walked], rotation=35, ha="right", fontsize=8)
        right.set_ylabel("path / full scan's path")
        right.legend()
        right.set_title("path, against the full scan with the same perception")
        fig.tight_layout()
        written.append(_save(fig, folder / "ablation.png"))
    teams = [(key, paper, path) for key, paper, path in (("agents", PAPER_AGENTS, "agents"),
                                                         ("turns", PAPER_TURNS, "questions in turn"))
             if report[key] is not None]
    if teams:
        fig, axes = plt.subplots(2, len(teams), figsize=(6 * len(teams), 8), squeeze=False)
        for column, (key, paper, label) in enumerate(teams):
            settings = report[key]["settings"]
            n = [int(k) for k in settings]
            s = list(settings.values())
            up, acc = axes[0][column], axes[1][column]
            speed = np.array([v["speed_up"] or np.nan for v in s])
            up.errorbar(n, speed, yerr=_error(speed, [v["speed_up_ci"] for v in s]),
                        marker="o", capsize=3, label="keqa, GT segmentation (95% bootstrap)")
            up.plot(list(paper), [v[2] for v in paper.values()], marker="s", linestyle="--",
                    label="paper (full system)")
            for axis in (up, acc):
                axis.set_xticks(sorted(set(n) | set(paper)))
            up.set_xlabel(label)
            up.set_ylabel("speed-up of the path")
            up.legend()
            a = np.array([v["accuracy"] for v in s])
            acc.errorbar(n, a, yerr=_error(a, [v["accuracy_ci"] for v in s]),
                         marker="o", capsize=3, label="keqa, GT segmentation (95% Wilson)")
            acc.plot(list(paper), [v[0] for v in paper.values()], marker="s", linestyle="--",
                     label="paper (full system)")
            acc.set_xlabel(label)
            acc.set_ylabel("answers right (%)")
            acc.set_ylim(0, 105)
            acc.legend()
            up.set_title(f"{label}: {report[key]['rooms']} rooms")
        fig.tight_layout()
        written.append(_save(fig, folder / "agents_turns.png"))
    return written


def _error(values, intervals):
    """matplotlib's yerr (distances below and above) from (low, high) intervals; none where unknown."""
    import numpy as np

    low = np.array([np.nan if i[0] is None else i[0] for i in intervals], dtype=float)
    high = np.array([np.nan if i[1] is None else i[1] for i in intervals], dtype=float)
    return np.nan_to_num(np.clip([values - low, high - values], 0, None))


def _save(fig, path: Path) -> Path:
    import matplotlib.pyplot as plt

    try:
        fig.savefig(path, dpi=110)
    except OSError as err:
        raise BadInput(f"cannot write {path}: {err.strerror}") from None
    finally:
        plt.close(fig)
    return path
