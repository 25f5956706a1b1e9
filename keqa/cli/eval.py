"""``keqa eval``: measure the models and the baselines on the dataset."""

from __future__ import annotations

import json

import typer
from rich.console import Console
from rich.table import Table

from pathlib import Path

from keqa.dataset.trees import QUESTION_TYPES
from keqa.db import connect

app = typer.Typer(help="Measure keqa on the generated dataset.", no_args_is_help=True)
console = Console()

NAMES = {"pointer": "keqa (pointer, grammar-constrained)", "baseline": "attention LSTM (paper's method)",
         "priori": "Priori", "blindfold": "Blindfold", "without_kg": "without knowledge graph"}


@app.command()
def synth(
    subset: str = typer.Option("keqa", "--subset", help="keqa or extension."),
    split: str = typer.Option("test", "--split", help="test or train."),
    as_json: bool = typer.Option(False, "--json", help="Print JSON."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress bars."),
) -> None:
    """Answer accuracy on the ground-truth scene graphs, exact match and execution, by question type."""
    from keqa.eval.synth import evaluate

    with connect() as conn:
        report = evaluate(conn, subset, split, progress=not quiet and not as_json)
    if as_json:
        print(json.dumps(report, indent=2))
        return
    for population, title in (("first_per_room", "first question of each room"), ("all", "all questions")):
        part = report[population]
        table = Table(title=f"{subset} {split}, {title} (%)")
        table.add_column("method")
        table.add_column("measure")
        for t in (*QUESTION_TYPES, "all"):
            table.add_column(t, justify="right")
        for measure in ("answer_accuracy", "exact_match", "execution"):
            for method, scores in part[measure].items():
                table.add_row(NAMES[method], measure.replace("_", " "), *(f"{scores.get(t, 0):.1f}"
                                                                          for t in (*QUESTION_TYPES, "all")))
        console.print(table)


ROBUSTNESS_SETS = [Path("tests/data/paraphrases.jsonl"), Path("tests/data/paraphrases_blind.jsonl"),
                   Path("tests/data/paraphrases_everyday.jsonl")]


@app.command()
def paraphrases(
    paths: list[Path] = typer.Argument(None, help="JSONL files of room, type, paraphrase, answer (and canonical, "
                                       "or the intended program) (default: the three hand-written sets in "
                                       "tests/data)."),
    beam: int = typer.Option(None, "--beam", min=1, max=16, help="Beam width of the grammar-guided search "
                             "(1: greedy; default: keqa's)."),
    as_json: bool = typer.Option(False, "--json", help="Print JSON."),
) -> None:
    """Robustness: the share of hand-written rephrasings answered as their canonical question is."""
    from keqa.errors import BadInput
    from keqa.eval.synth import paraphrases as run, read_robustness_set

    paths = paths or ROBUSTNESS_SETS
    for path in paths:
        if not path.is_file():
            raise BadInput(f"no file {path}", hint="the robustness sets are tests/data/paraphrases*.jsonl in a checkout")
        read_robustness_set(path)      # a malformed file says so before the model loads
    with connect() as conn:
        reports = {str(path): run(conn, path, beam) for path in paths}
    if as_json:
        print(json.dumps(reports, indent=2))
        return
    for path, report in reports.items():
        agree, refused = report["agree"], report["refused"]
        console.print(f"{path}: {report['questions']} rephrased questions answered as their canonical ones: "
                      f"{agree['all']:.1f}% (" + ", ".join(f"{t} {agree.get(t, 0):.1f}%" for t in QUESTION_TYPES)
                      + f"); refused {refused['all']:.1f}%", highlight=False)
        for miss in report["misses"]:
            why = f"refused: {miss['refused']}" if miss["refused"] else f"canonical: {miss['canonical']}"
            console.print(f"  [dim]missed:[/dim] {miss['paraphrase']}  [dim]({why})[/dim]", highlight=False)


@app.command()
def memory(
    perception: str = typer.Option("gt", "--perception", help="Perception mode: gt, noisy, learned."),
    flag: list[str] = typer.Option(None, "--perception-flag", metavar="KEY=VALUE",
                                   help="A flag of the perception mode (repeat for more), as keqa scan takes."),
    rooms: int = typer.Option(10, "--rooms", min=1, help="Test rooms to scan (every test FloorPlan once per 20)."),
    voxel: float = typer.Option(0.05, "--voxel", help="Voxel size in metres."),
    rescan: bool = typer.Option(False, "--rescan", help="Scan again even where a finished scan exists."),
    as_json: bool = typer.Option(False, "--json", help="Print JSON."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress bar."),
) -> None:
    """Reconstruction after a full scan: object precision/recall, relation F1, answer accuracy of the
    ground-truth programs on the memory."""
    from tqdm import tqdm

    from keqa.eval.memory import evaluate
    from keqa.perception.fusion import check_voxel

    from keqa.perception import make_perception
    from keqa.perception.base import parse_flags

    check_voxel(voxel)
    flags = parse_flags(flag)
    make_perception(perception, **flags)     # a bad mode or flag is an error now, not after a scan
    bar = None if quiet or as_json else tqdm(total=rooms, desc="rooms", unit="room")
    with connect() as conn:
        report = evaluate(conn, perception, rooms, voxel, rescan,
                          progress=(lambda *_: bar.update(1)) if bar is not None else None, flags=flags)
    if bar is not None:
        bar.close()
    if as_json:
        print(json.dumps(report, indent=2))
        return
    fmt = lambda v: "-" if v is None else f"{v:.3f}"  # noqa: E731
    console.print(f"{report['rooms']} test rooms, perception {perception}"
                  + "".join(f" {k}={v}" for k, v in flags.items()) + f", voxel {voxel} m, full scan")
    console.print(f"objects: precision {fmt(report['object_precision'])}, recall {fmt(report['object_recall'])} "
                  f"({report['objects']['matched']} matched of {report['objects']['perceived']} perceived, "
                  f"{report['objects']['truth']} in the ground truth)")
    console.print(f"relations: precision {fmt(report['relation_precision'])}, recall {fmt(report['relation_recall'])}, "
                  f"F1 {fmt(report['relation_f1'])}")
    acc = report["answer_accuracy"]
    console.print(f"answers of the ground-truth programs on memory: {acc['all']:.1f}% of {report['questions']} ("
                  + ", ".join(f"{t} {acc[t]:.1f}%" for t in QUESTION_TYPES if t in acc)
                  + f"); first question per room and subset {report['answer_accuracy_first_per_room']:.1f}%")


@app.command()
def explore(
    name: str = typer.Option("explore", "--name", help="The evaluation's name: its episodes are recorded under it, "
                             "and a second run resumes or re-scores it."),
    policy: list[str] = typer.Option(None, "--policy", help="Policies to compare (repeat): mcts, greedy, frontier, "
                                     "full. Default: all four."),
    rooms: int = typer.Option(20, "--rooms", min=1, help="Test rooms (stratified by room type)."),
    subset: list[str] = typer.Option(None, "--subset", help="keqa and/or extension (default both)."),
    perception: str = typer.Option("gt", "--perception", help="gt, noisy or learned."),
    max_steps: int = typer.Option(None, "--max-steps", min=1, help="Step budget (frames) of an episode."),
    seed: int = typer.Option(0, "--seed", help="The planners' seed."),
    score_only: bool = typer.Option(False, "--score-only", help="Score the recorded episodes; run nothing."),
    limit: int = typer.Option(None, "--limit", min=1, help="Run at most this many episodes now (the next run "
                              "goes on from there)."),
    workers: int = typer.Option(None, "--workers", min=1, max=64, help="Episodes run side by side, by processes "
                                "or Ray tasks (each episode run once: they hold a lock on what they run). Default 1; "
                                "with --address, the Ray cluster's CPUs."),
    backend: str = typer.Option("local", "--backend", help="local (processes on this machine) or ray (Ray tasks; "
                                "needs keqa's ray extra)."),
    address: str = typer.Option(None, "--address", help="The Ray cluster to run on (ray.init's address: "
                                "ray://HEAD:10001, HOST:6379 or auto); without it, a local Ray instance."),
    markdown: Path = typer.Option(None, "--markdown", help="Also write the table as Markdown to this file."),
    csv_file: Path = typer.Option(None, "--csv", help="Also write the table as CSV to this file."),
    as_json: bool = typer.Option(False, "--json", help="Print JSON."),
) -> None:
    """The exploring agent against the full scan on test rooms: episodes recorded, then scored."""
    from keqa.db import migrate
    from keqa.eval import explore as evaluation

    from keqa.errors import BadInput
    from keqa.eval.explore import episode_line
    from keqa.paths import writable_file

    policies = policy or ["mcts", "greedy", "frontier", "full"]
    evaluation.check_backend(backend, address)      # before any work: an unknown one, Ray not installed
    for path, what in ((markdown, "--markdown"), (csv_file, "--csv")):
        if path is not None:
            writable_file(path, what)       # before hours of episodes, not after

    def progress(done, total, q, p, out):
        console.print(f"[{done}/{total}] {q[0]} {q[1]} {p}: {episode_line(out)}", highlight=False)

    migrate.migrate()
    with connect() as conn:
        if not score_only:
            evaluation.run(conn, name, policies, rooms, tuple(subset or ("keqa", "extension")), perception,
                           max_steps, seed, None if as_json else progress, limit, workers, backend, address)
        report = evaluation.score(conn, name)
    for path, text in ((markdown, evaluation.markdown), (csv_file, evaluation.csv_text)):
        if path is not None:
            try:
                path.write_text(text(report))
            except OSError as err:
                raise BadInput(f"cannot write {path}: {err.strerror}") from None
    if as_json:
        print(json.dumps(report, indent=2))
        return
    if not console.is_terminal:     # fifteen columns: a pipe or a file gets the Markdown table
        print(f"{name}: first question per test room and subset (answers %, path m)\n")
        print(evaluation.markdown(report), end="")
    table = Table(title=f"{name}: first question per test room and subset (answers %, path m)")
    for col in evaluation.COLUMNS:
        table.add_column(col)
    for row in evaluation.table_rows(report):
        table.add_row(*row)
    if console.is_terminal:
        console.print(table)
    common = report["common"]
    if common.get("pairs"):
        console.print(f"on the {common['pairs']} questions every policy has ({', '.join(common['rooms'])}): " + "; ".join(
            f"{p} {c['accuracy']:.1f}% at {c['path_m']:.2f} m" for p, c in common["policies"].items()), highlight=False)


@app.command()
def turns(
    name: str = typer.Option("turns", "--name", help="The evaluation's name: its episodes are recorded under it, "
                             "and a second run goes on from the last recorded turn or re-scores it."),
    rooms: int = typer.Option(20, "--rooms", min=1, help="Test rooms (stratified by room type)."),
    turns: int = typer.Option(10, "--turns", min=1, max=50, help="Questions asked in turn per room."),
    subset: str = typer.Option("keqa", "--subset", help="keqa or extension."),
    policy: str = typer.Option("mcts", "--policy", help="mcts, greedy or frontier."),
    perception: str = typer.Option("gt", "--perception", help="gt, noisy or learned."),
    max_steps: int = typer.Option(None, "--max-steps", min=1, help="Step budget (frames) of each question's episode."),
    seed: int = typer.Option(0, "--seed", help="The planner's seed."),
    limit: int = typer.Option(None, "--limit", min=1, help="Run at most this many episodes now."),
    workers: int = typer.Option(None, "--workers", min=1, max=64, help="Processes side by side, a room each "
                                "at a time (default 1)."),
    score_only: bool = typer.Option(False, "--score-only", help="Score the recorded episodes; run nothing."),
    markdown: Path = typer.Option(None, "--markdown", help="Also write the table as Markdown to this file."),
    as_json: bool = typer.Option(False, "--json", help="Print JSON."),
) -> None:
    """Several questions in turn per test room, each exploring the run the one before it left: accuracy,
    mean path per question and speed-up for 1, 2, 3, 4, 5 and 10 questions."""
    from keqa.db import migrate
    from keqa.errors import BadInput
    from keqa.eval import turns as evaluation
    from keqa.paths import writable_file

    if subset not in ("keqa", "extension"):
        raise BadInput(f"unknown subset {subset!r}", hint="keqa or extension")
    if markdown is not None:
        writable_file(markdown, "--markdown")

    def progress(*episode):
        console.print(evaluation.line(*episode), highlight=False)

    migrate.migrate()
    with connect() as conn:
        if not score_only:
            evaluation.run(conn, name, rooms, turns, subset, policy, perception, max_steps, seed,
                           None if as_json else progress, limit, workers)
        report = evaluation.score(conn, name)
    _report(report, evaluation.markdown(report), markdown, as_json,
            f"{name}: questions in turn per test room ({report['rooms']} rooms)")


@app.command()
def agents(
    name: str = typer.Option("agents", "--name", help="The evaluation's name: its episodes are recorded under it, "
                             "and a second run goes on with those not recorded or re-scores them."),
    rooms: int = typer.Option(20, "--rooms", min=1, help="Test rooms (stratified by room type)."),
    agents: str = typer.Option("1,2,3,4,5", "--agents", help="Agent counts, 1 to 5 (one agent is the reference)."),
    subset: str = typer.Option("keqa", "--subset", help="keqa or extension."),
    policy: str = typer.Option("mcts", "--policy", help="mcts, greedy or frontier."),
    perception: str = typer.Option("gt", "--perception", help="gt, noisy or learned."),
    max_steps: int = typer.Option(None, "--max-steps", min=1, help="Step budget (frames of all agents) of an episode."),
    seed: int = typer.Option(0, "--seed", help="The planner's seed."),
    limit: int = typer.Option(None, "--limit", min=1, help="Run at most this many episodes now."),
    workers: int = typer.Option(None, "--workers", min=1, max=64, help="Processes side by side, a room each "
                                "at a time (default 1)."),
    score_only: bool = typer.Option(False, "--score-only", help="Score the recorded episodes; run nothing."),
    markdown: Path = typer.Option(None, "--markdown", help="Also write the table as Markdown to this file."),
    as_json: bool = typer.Option(False, "--json", help="Print JSON."),
) -> None:
    """Several agents in one room, one memory, per test room's first question: accuracy, the longest
    agent's path and the speed-up against one agent, for each number of agents."""
    from keqa.db import migrate
    from keqa.errors import BadInput
    from keqa.eval import agents as evaluation
    from keqa.paths import writable_file

    counts = evaluation.parse_agents(agents)
    if subset not in ("keqa", "extension"):
        raise BadInput(f"unknown subset {subset!r}", hint="keqa or extension")
    if markdown is not None:
        writable_file(markdown, "--markdown")

    def progress(*episode):
        console.print(evaluation.line(*episode), highlight=False)

    migrate.migrate()
    with connect() as conn:
        if not score_only:
            evaluation.run(conn, name, rooms, tuple(counts), subset, policy, perception, max_steps, seed,
                           None if as_json else progress, limit, workers)
        report = evaluation.score(conn, name)
    _report(report, evaluation.markdown(report), markdown, as_json,
            f"{name}: agents in one room, one memory ({report['rooms']} rooms)")


@app.command()
def paper(
    name: str = typer.Option("paper", "--name", help="The evaluation's name: its four parts are recorded under "
                             "NAME/gt, NAME/learned, NAME/agents and NAME/turns; a second run goes on or re-scores."),
    rooms: str = typer.Option("100", "--rooms", help="Test rooms (stratified by room type), or all."),
    parts: str = typer.Option("gt,learned,agents,turns", "--parts", help="What to run: gt and learned (full scan and "
                              "MCTS with each perception), agents (1-5), turns (10 in turn)."),
    workers: int = typer.Option(None, "--workers", min=1, max=64, help="Processes side by side (episodes of the "
                                "gt and learned parts; rooms of agents and turns)."),
    max_steps: int = typer.Option(None, "--max-steps", min=1, help="Step budget (frames) of an episode."),
    seed: int = typer.Option(0, "--seed", help="The planners' and the bootstrap's seed."),
    limit: int = typer.Option(None, "--limit", min=1, help="Run at most this many episodes now (the next run "
                              "goes on from there)."),
    score_only: bool = typer.Option(False, "--score-only", help="Score the recorded episodes; run nothing."),
    out: Path = typer.Option(None, "--out", help="A folder to write tables.md, tables.csv, ablation.png and "
                             "agents_turns.png to."),
    as_json: bool = typer.Option(False, "--json", help="Print JSON."),
) -> None:
    """The paper's tables, ours beside the paper's: the ablation, the Extension subset, several agents and
    questions in turn, each figure with its 95% interval; recorded as they run, resumable."""
    from tqdm import tqdm

    from keqa.db import migrate
    from keqa.errors import BadInput
    from keqa.eval import paper as evaluation
    from keqa.paths import writable_dir

    n_rooms = evaluation.parse_rooms(rooms)
    chosen = tuple(evaluation.parse_parts(parts))
    if out is not None:
        writable_dir(out, "--out")        # before hours of episodes, not after
    migrate.migrate()
    with connect() as conn:
        if not score_only:
            bar = None if as_json else tqdm(total=evaluation.expected(conn, n_rooms, chosen),
                                            initial=evaluation.recorded(conn, name, chosen), desc="episodes",
                                            unit=" episodes")

            def progress(line: str | None) -> None:
                if line is None:        # a part is done: what worker processes ran counts too
                    bar.n = evaluation.recorded(conn, name, chosen)
                    bar.refresh()
                    return
                bar.write(line)
                bar.update(1)

            try:
                evaluation.run(conn, name, n_rooms, chosen, workers, max_steps, seed, limit,
                               None if bar is None else progress)
            finally:
                if bar is not None:
                    bar.close()
        report = evaluation.score(conn, name, seed)
    if out is not None:
        try:
            (out / "tables.md").write_text(evaluation.markdown(report))
            (out / "tables.csv").write_text(evaluation.csv_text(report))
        except OSError as err:
            raise BadInput(f"cannot write to {out}: {err.strerror}") from None
        evaluation.plots(report, out)
    if as_json:
        print(json.dumps(report, indent=2))
        return
    print(f"{name}: the paper's tables, ours beside the paper's\n")
    print(evaluation.markdown(report), end="")
    if out is not None:
        console.print(f"\nwritten to {out}: tables.md, tables.csv and the plots", highlight=False)


def _report(report: dict, table: str, markdown: Path | None, as_json: bool, title: str) -> None:
    """An evaluation's score: its Markdown table to ``markdown`` if given, then JSON or the title and table."""
    from keqa.errors import BadInput

    if markdown is not None:
        try:
            markdown.write_text(table)
        except OSError as err:
            raise BadInput(f"cannot write {markdown}: {err.strerror}") from None
    if as_json:
        print(json.dumps(report, indent=2))
        return
    print(title + "\n")
    print(table, end="")


@app.command()
def segmentation(
    rooms: int = typer.Option(40, "--rooms", min=1, help="Test rooms to render frames from (8 views each)."),
    seed: int = typer.Option(0, "--seed", help="Seeds the rooms, poses and lighting."),
    top: int = typer.Option(20, "--top", min=1, help="Categories to list, most frequent first."),
    threads: int = typer.Option(None, "--threads", min=1, help="Torch threads while perceiving, as timed "
                                "(1: one CPU core; default: torch's)."),
    as_json: bool = typer.Option(False, "--json", help="Print JSON (every category)."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress bars."),
) -> None:
    """Perception on test rooms: IoU per category, mIoU and pixel accuracy of the learned and noisy modes."""
    from keqa.eval.segmentation import evaluate

    with connect() as conn:
        report = evaluate(conn, rooms=rooms, seed=seed, progress=not quiet and not as_json, threads=threads)
    if as_json:
        print(json.dumps(report, indent=2))
        return
    modes = list(report["modes"])
    rooms_seen = f"{report['rooms']} test room" + ("s" if report["rooms"] != 1 else "")
    table = Table(title=f"segmentation on {report['frames']} frames of {rooms_seen} ({report['size']}), IoU %")
    table.add_column("category")
    table.add_column("pixels %", justify="right")
    for m in modes:
        table.add_column(m, justify="right")
    for category, share in list(report["pixel_share"].items())[:top]:
        table.add_row(category, f"{share:.2f}", *(f"{report['modes'][m]['iou'][category]:.1f}" for m in modes))
    n = len(report["pixel_share"])
    table.add_row(f"mean over the {n} categories seen (mIoU)", "", *(f"{report['modes'][m]['miou']:.1f}" for m in modes))
    table.add_row("background (walls, ceiling)", f"{report['background_share']:.2f}",
                  *(f"{report['modes'][m]['background_iou']:.1f}" for m in modes))
    table.add_row("pixel accuracy (all / object pixels)", "",
                  *(f"{report['modes'][m]['pixel_accuracy']:.1f} / {report['modes'][m]['object_pixel_accuracy']:.1f}"
                    for m in modes))
    table.add_row(f"ms a frame (median, {report['threads']} thread" + ("s" * (report["threads"] != 1)) + ")", "",
                  *("–" if report["modes"][m]["ms_per_frame_median"] is None
                    else f"{report['modes'][m]['ms_per_frame_median']:.1f}" for m in modes))
    console.print(table)
