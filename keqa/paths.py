"""Where keqa keeps its own files: the embedded database, staged extension files, caches.

Everything sits under one home, ``KEQA_HOME`` if set, else the user's data directory.
"""

import os
from pathlib import Path

import platformdirs


def keqa_home() -> Path:
    home = os.environ.get("KEQA_HOME")
    path = Path(home) if home else Path(platformdirs.user_data_dir("keqa", appauthor=False))
    path.mkdir(parents=True, exist_ok=True)
    return path.resolve()


def cache_dir() -> Path:
    env = os.environ.get("KEQA_CACHE_DIR")
    path = Path(env) if env else Path(platformdirs.user_cache_dir("keqa", appauthor=False))
    path.mkdir(parents=True, exist_ok=True)
    return path.resolve()


def resource_dir(name: str) -> Path:
    """A folder of the repository's database sources: ``sql``, ``migrations`` or ``extension``.

    An installed wheel carries them under keqa/_resources; a checkout (or an editable install)
    has them at the top of the repository.
    """
    packaged = Path(__file__).parent / "_resources" / name
    if packaged.is_dir():
        return packaged
    checkout = Path(__file__).resolve().parent.parent
    return checkout / ("extensions/keqa" if name == "extension" else name)
