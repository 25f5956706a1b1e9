"""``keqa train``: train the models on the dataset's train split."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.console import Console

from keqa.db import connect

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

    with connect() as conn:
        checkpoint = train.train(conn, model, epochs=epochs, seed=seed, limit=limit, progress=not quiet)
    path = checkpoint.save(out or train.trained_path(model))
    made = checkpoint.made
    console.print(f"trained {model} on {made['examples']:,} questions, {made['epochs']} epochs, seed {made['seed']}, "
                  f"in {made['seconds']:.0f} s; wrote {path} ({path.stat().st_size / 1e6:.1f} MB)")
