"""Files written whole or not at all: a temporary name beside the target, renamed into place.

``os.replace`` is atomic within a file system, so a failed or interrupted write leaves the
earlier file as it was. GIFs (:func:`restaurant_marl.save_gif`) and every output of the
command-line tool go through :func:`atomic_path`.
"""

from __future__ import annotations

import contextlib
import os
import uuid
from pathlib import Path
from typing import Iterator

__all__ = ["atomic_path", "temp_name"]


def temp_name(path: Path) -> Path:
    """A hidden, unique name beside ``path`` that keeps its suffix (writers infer formats from it)."""
    return path.with_name(f".{path.stem}.{uuid.uuid4().hex[:12]}.tmp{path.suffix}")


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside ``path``: renamed onto ``path`` when the block succeeds,
    removed when it raises (an interrupt included), so ``path`` is never half written."""
    target = Path(path)
    temp = temp_name(target)
    os.close(os.open(temp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))  # never reuse a name
    try:
        yield temp
        with open(temp, "rb+") as f:
            os.fsync(f.fileno())
        os.replace(temp, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(temp)
        raise
