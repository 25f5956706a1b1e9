"""``keqa train``: train the models on the dataset's train split."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.console import Console

from keqa.db import connect
from keqa.errors import BadInput
from keqa.paths import writable_file

app = typer.Typer(help="Train keqa's models on the generated dataset.", no_args_is_help=True)
console = Console()


@app.command()
def synth(
    model: str = typer.Option("pointer", "--model", help="pointer (ours), baseline (the paper's attention "
                              "LSTM over SQL tokens) or blindfold (question to answer)."),
    epochs: int = typer.Option(None, "--epochs", min=1, help="Passes over the train split (default: the model's)."),
    seed: int = typer.Option(0, "--seed", help="The same seed, data and machine give the same weights."),
    limit: int = typer.Option(None, "--limit", min=1, help="Train on this many questions only (a quick look)."),
    out: Path = typer.Option(None, "--out", help="Where to write the checkpoint (default: models/MODEL.pt in "
                             "keqa's home, which keqa then uses instead of the shipped one)."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress bars."),
) -> None:
    """Train a text-to-SQL model (or Blindfold) on both subsets' train questions."""
    from keqa.synth import train

    if model not in ("pointer", "baseline", "blindfold"):
        raise BadInput(f"unknown model {model!r}", hint="pointer, baseline or blindfold")
    writable_file(out or train.trained_path(model), "--out", make_folder=out is None)
    with connect() as conn:
        checkpoint = train.train(conn, model, epochs=epochs, seed=seed, limit=limit, progress=not quiet)
    path = checkpoint.save(out or train.trained_path(model))
    made = checkpoint.made
    console.print(f"trained {model} on {made['examples']:,} questions, {made['epochs']} epochs, seed {made['seed']}, "
                  f"in {made['seconds']:.0f} s ({made['cpu_seconds']:.0f} CPU-s on {made['threads']} threads); "
                  f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB)")


@app.command()
def segmentation(
    frames: int = typer.Option(None, "--frames", min=1, help="Frames to render from the training rooms "
                               "(default 2400: 8 views of each of 300 rooms)."),
    epochs: int = typer.Option(None, "--epochs", min=1, help="Passes over the frames (default 4)."),
    seed: int = typer.Option(0, "--seed", help="Seeds the rooms, poses, lighting and the weights."),
    size: int = typer.Option(None, "--size", help="Network input width and height in pixels (default 96; "
                             "a multiple of 16)."),
    out: Path = typer.Option(None, "--out", help="Where to write the checkpoint (default: models/segmentation.pt "
                             "in keqa's home, which keqa then uses instead of the shipped one)."),
    no_cache: bool = typer.Option(False, "--no-cache", help="Render the frames anew instead of reading the "
                                  "ones cached under keqa's home."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress bars."),
) -> None:
    """Train the learned perception's segmentation network on frames rendered from the training rooms."""
    from keqa.perception import segnet, train

    size = segnet.check_size(train.DEFAULT_SIZE if size is None else size)   # before the database: at once
    writable_file(out or segnet.trained_path(), "--out", make_folder=out is None)
    with connect() as conn:
        checkpoint = train.train(conn, frames=frames or train.DEFAULT_FRAMES, epochs=epochs or train.DEFAULT_EPOCHS,
                                 seed=seed, size=size, cache=not no_cache, progress=not quiet)
    path = checkpoint.save(out or segnet.trained_path())
    made = checkpoint.made
    console.print(f"trained segmentation on {made['frames']:,} frames of {made['rooms']} training rooms, "
                  f"{made['epochs']} epochs, seed {made['seed']}, {made['size']}px, in {made['seconds']:.0f} s "
                  f"(rendering {made['render_seconds']:.0f} s); wrote {path} ({path.stat().st_size / 1e6:.1f} MB)",
                  highlight=False)
