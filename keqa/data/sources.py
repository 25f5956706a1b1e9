"""Where the source data is, file by file.

Looked for, in order: ``KEQA_DATA_DIR``; ``../shared/data`` beside a checkout of keqa (the one an
editable install runs from, or the one the current directory is in, since ``pip install .`` puts
the package elsewhere); the user cache, where ``keqa data fetch`` puts what it downloads. A missing file is an error that names it
and says how to get it.
"""

from __future__ import annotations

import os
from pathlib import Path

from keqa.errors import DataMissing
from keqa.paths import cache_dir

# Every file keqa reads, relative to the data root (the layout of each folder's SOURCE.md).
FILES = {
    "conceptnet/cn100k/train.txt",
    "conceptnet/cn100k/valid.txt",
    "conceptnet/cn100k/test.txt",
    "conceptnet/twc/train/conceptnet_subgraph.txt",
    "conceptnet/twc/valid/conceptnet_subgraph.txt",
    "conceptnet/twc/train/entities.txt",
    "conceptnet/twc/valid/entities.txt",
    "conceptnet/aloof/conceptnet56_house_object_edges.tsv",
    "conceptnet/aloof/objects_house.json",
    "conceptnet/thor_type_aliases.tsv",
    "conceptnet/coverage_by_type.tsv",
    "ai2thor/ithor_scene_metadata.json.gz",
    "ai2thor/rearrange2022_train.json.gz",
    "ai2thor/rearrange2022_val.json.gz",
    "ai2thor/rearrange2022_test.json.gz",
    "ai2thor/ai2thor_receptacle_restrictions.json",
    "ai2thor/ithor_object_types_summary.json",
    "ai2thor/procthor_placement_annotations.json",
    "ai2thor/procthor_receptacles.json",
    "ai2thor/procthor_asset_database.json.gz",
    "ai2thor/rearrange_object_type_properties.json",
    "ai2thor/alfred_object_constants.json",
}


def _is_checkout(folder: Path) -> bool:
    pyproject = folder / "pyproject.toml"
    return pyproject.is_file() and 'name = "keqa"' in pyproject.read_text(errors="replace")


def checkout_data_dirs() -> list[Path]:
    """``../shared/data`` beside the checkout keqa runs from, and beside the one the current
    directory is in (if different)."""
    here = Path.cwd().resolve()
    candidates = [Path(__file__).resolve().parents[2], here, *here.parents]
    roots = []
    for folder in candidates:
        if _is_checkout(folder):
            data = folder.parent / "shared" / "data"
            if data not in roots:
                roots.append(data)
    return roots


def fetched_data_dir() -> Path:
    return cache_dir() / "data"


def data_file(relative: str) -> Path:
    """The path of a source data file, e.g. ``data_file("conceptnet/cn100k/train.txt")``."""
    if relative not in FILES:
        raise ValueError(f"{relative} is not a keqa source data file")
    env = os.environ.get("KEQA_DATA_DIR")
    roots = [Path(env)] if env else [*checkout_data_dirs(), fetched_data_dir()]
    for root in roots:
        path = root / relative
        if path.is_file():
            return path
    looked = ", ".join(str(r / relative) for r in roots)
    how = ("KEQA_DATA_DIR is set, so keqa looks only there; unset it or put the file there"
           if env else "run `keqa data fetch` to download it, or set KEQA_DATA_DIR to a folder that has it")
    raise DataMissing(f"source data file {relative} not found (looked in {looked})", hint=how)
