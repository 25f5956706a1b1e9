"""Where keqa keeps its own files: the embedded database, staged extension files, caches.

Everything sits under one home, ``KEQA_HOME`` if set, else the user's data directory.
"""

import os
from pathlib import Path

import platformdirs

from keqa.errors import BadInput


def keqa_home() -> Path:
    home = os.environ.get("KEQA_HOME")
    path = Path(home) if home else Path(platformdirs.user_data_dir("keqa", appauthor=False))
    try:
        path.mkdir(parents=True, exist_ok=True)
        if not os.access(path, os.W_OK | os.X_OK):
            raise PermissionError(13, "Permission denied")
    except OSError as err:
        raise BadInput(f"keqa's home {path} is not a usable folder: {err.strerror or err}",
                       hint="set KEQA_HOME to a writable folder, or unset it") from None
    return path.resolve()


def _blocking_parent(path: Path) -> Path | None:
    for folder in path.parents:
        if folder.exists():
            return None if folder.is_dir() else folder
    return None


def writable_file(path: Path, what: str, make_folder: bool = False) -> Path:
    """``path`` if a file can be written there, else BadInput naming ``what`` (the option). Its
    folder must exist, unless ``make_folder`` (keqa's own default paths). Called before any work,
    so that a bad path fails at once."""
    path = Path(path)
    hint = f"choose a file in a writable folder for {what}"
    if path.is_dir():
        raise BadInput(f"cannot write {path}: it is a directory", hint=hint)
    blocking = _blocking_parent(path)
    if blocking is not None:
        raise BadInput(f"cannot write {path}: {blocking} is not a directory", hint=hint)
    if not make_folder and not path.parent.is_dir():
        raise BadInput(f"cannot write {path}: there is no folder {path.parent}", hint=hint)
    existed = path.exists()
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(path, "a"):
            pass
        if not existed:
            path.unlink()
    except OSError as err:
        raise BadInput(f"cannot write {path}: {err.strerror or err}", hint=hint) from None
    return path


def writable_dir(path: Path, what: str) -> Path:
    """``path`` if it is (or can be made) a folder keqa can write into, else BadInput."""
    path = Path(path)
    hint = f"choose a writable folder for {what}"
    if path.exists() and not path.is_dir():
        raise BadInput(f"cannot write into {path}: it is not a directory", hint=hint)
    blocking = _blocking_parent(path)
    if blocking is not None:
        raise BadInput(f"cannot write into {path}: {blocking} is not a directory", hint=hint)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise BadInput(f"cannot write into {path}: {err.strerror or err}", hint=hint) from None
    if not os.access(path, os.W_OK | os.X_OK):
        raise BadInput(f"cannot write into {path}: permission denied", hint=hint)
    return path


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
