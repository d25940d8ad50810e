"""Writing a run's files safely: atomic renames, one run per output folder, no stale leftovers.

A run's outputs are complete or absent: each file is written to a temporary name in its own
folder and renamed into place (``os.replace`` is atomic within a file system), so an interrupted
or failed run leaves the previous files as they were. :class:`OutputLock` keeps two runs from
interleaving their files in one folder, and :func:`remove_stale` drops the files an earlier run
wrote that this run did not, so a folder holds one run's results.
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path
from typing import Callable, Iterable

from restaurant_marl.files import atomic_path, temp_name

try:
    import fcntl
except ModuleNotFoundError:  # Windows: an exclusive create stands in for flock
    fcntl = None

__all__ = ["LOCK_NAME", "OutputError", "OutputLock", "atomic_path", "atomic_write_text", "write_all",
           "prepare_output_dir", "remove_stale"]

LOCK_NAME = ".restaurant-marl.lock"


class OutputError(Exception):
    """An output folder or file that cannot be used: a file in the way, no permission, in use."""


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """Replace ``path`` with ``text`` (UTF-8) in one rename."""
    with atomic_path(path) as temp:
        temp.write_text(text, encoding="utf-8")


def write_all(folder: str | os.PathLike, writers: dict[str, Callable[[Path], None]]) -> list[str]:
    """Write each named file of ``folder`` with its writer (given a temporary path), then rename
    them all: if any writer fails, none is renamed and the folder keeps its earlier files."""
    with contextlib.ExitStack() as stack:
        temps = {name: stack.enter_context(atomic_path(Path(folder) / name)) for name in writers}
        for name, write in writers.items():
            write(temps[name])
    return list(writers)


def prepare_output_dir(path: str | os.PathLike, names: Iterable[str] = ("probe",)) -> Path:
    """The folder ``path``, created if missing and checked writable by writing the temporary file
    of each output ``name`` in it (a name too long fails here too), and no output name taken by
    a folder, so a run fails before its work rather than after it."""
    folder = Path(path)
    if folder.exists() and not folder.is_dir():
        raise OutputError(f"output folder {folder} is an existing file")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        for name in names:
            target = folder / name
            if target.exists() and not target.is_file():
                raise OutputError(f"output {target} exists and is not a file; move it or choose another --out")
            probe = temp_name(target)  # a hidden unique name: no file of the user's is touched
            os.close(os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
            os.unlink(probe)
    except OSError as err:
        raise OutputError(f"cannot write to output folder {folder}: {err.strerror or err}") from None
    return folder


def remove_stale(folder: str | os.PathLike, known: Iterable[str], written: Iterable[str]) -> list[str]:
    """Remove the files named in ``known`` that this run did not write; nothing else is touched
    (the folder may hold the user's own files). Returns the names removed."""
    keep = set(written)
    removed = []
    for name in known:
        path = Path(folder) / name
        if name not in keep and (path.is_file() or path.is_symlink()):
            path.unlink()
            removed.append(name)
    return removed


class OutputLock:
    """An exclusive, non-blocking lock on an output folder for a whole run.

    With ``fcntl`` it is an ``flock`` on ``DIR/.restaurant-marl.lock``, released by the OS even
    when the process dies; the file stays (deleting it would let two runs lock two different
    files). Without ``fcntl`` the lock is the file itself, created exclusively and removed on
    release; a crash leaves it behind, and the error says to remove it.
    """

    def __init__(self, folder: str | os.PathLike) -> None:
        self.folder = Path(folder)
        self.path = self.folder / LOCK_NAME
        self._fd: int | None = None

    def __enter__(self) -> "OutputLock":
        self.acquire()
        return self

    def __exit__(self, *exc) -> None:
        self.release()

    def acquire(self) -> None:
        try:
            self._fd = self._flock() if fcntl is not None else self._create_exclusive()
        except OSError as err:
            raise OutputError(f"cannot lock output folder {self.folder}: {err.strerror or err}") from None

    def release(self) -> None:
        if self._fd is None:
            return
        os.close(self._fd)  # closing drops the flock
        self._fd = None
        if fcntl is None:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(self.path)

    def _busy(self, hint: str = "") -> OutputError:
        return OutputError(f"another restaurant-marl run is writing to {self.folder} (lock {self.path}); "
                           f"wait for it or choose another --out{hint}")

    def _flock(self) -> int:
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise self._busy() from None
        except BaseException:
            os.close(fd)
            raise
        return fd

    def _create_exclusive(self) -> int:
        try:
            return os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_EXCL, 0o666)
        except FileExistsError:
            raise self._busy("; if no run is active, remove the lock file") from None
