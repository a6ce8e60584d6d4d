"""Output folders and files that never overwrite a user's results nor leave partial files."""
from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from datetime import datetime
from pathlib import Path


def prepare_output_dir(path: str | Path, force: bool = False) -> Path:
    """Create ``path`` (and parents) and return it resolved.

    Raises ``FileExistsError`` when it exists and is not empty (unless ``force``), and
    ``NotADirectoryError`` when it (or a parent) is an existing file, naming the path either way.
    """
    path = Path(path).resolve()
    if path.exists() and not path.is_dir():
        raise NotADirectoryError(f"{path} is an existing file, not a folder; choose a new output folder")
    if path.exists() and any(path.iterdir()) and not force:
        raise FileExistsError(f"{path} exists and is not empty; choose a new output folder"
                              " (or pass --force to write into it)")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError) as exc:  # a parent is a file
        raise NotADirectoryError(f"{path}: cannot create the folder: {exc.strerror}"
                                 f" ({exc.filename})") from exc
    return path


def new_timestamped_dir(base: str | Path, now: datetime | None = None) -> Path:
    """A new folder ``base/<YYYYmmdd-HHMMSS>`` (``-2``, ``-3``, ... when that exists: two
    jobs started in the same second get different folders; mkdir is atomic)."""
    base = Path(base).resolve()
    base.mkdir(parents=True, exist_ok=True)
    stamp = (now or datetime.now()).strftime("%Y%m%d-%H%M%S")
    for i in range(1, 10_000):
        path = base / (stamp if i == 1 else f"{stamp}-{i}")
        try:
            path.mkdir()
            return path
        except FileExistsError:
            continue
    raise FileExistsError(f"{base}: no free folder name for {stamp}")


def write_atomic(path: str | Path, write: Callable[[object], None], binary: bool = False) -> Path:
    """Write a file through ``write(fh)`` into a temporary name beside it, then rename it into
    place: readers never see a partial file, and a failure (e.g. a full disk) leaves the old
    file (or none) and no temporary. Raises ``OSError`` naming ``path``."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".partial")
    try:
        with os.fdopen(fd, "wb" if binary else "w") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        raise OSError(exc.errno, f"cannot write {path}: {exc.strerror or exc}") from exc
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path


def write_text_atomic(path: str | Path, text: str) -> Path:
    """``write_atomic`` of a text."""
    return write_atomic(path, lambda fh: fh.write(text))


def write_report(folder: str | Path, lines: list[str]) -> Path:
    """``folder/report.md`` from markdown lines (atomically), and a line saying where it is."""
    path = write_text_atomic(Path(folder) / "report.md", "\n".join(lines) + "\n")
    print(f"report: {path}")
    return path
