"""Atomic writes: a file or a whole folder appears complete or not at all, never half-written.

Files are written to a temporary name beside their target and renamed into place; folders are built
beside their target and swapped in. Temporary names carry the writer's process id, so a later writer
can tell the leftovers of a killed one from the work of a live one. Modes follow the umask like any
new file (0644 / 0755 under the usual 022), not the 0600 / 0700 of :mod:`tempfile`.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import secrets
import shutil
from collections.abc import Callable, Iterator
from pathlib import Path

from broadbench.errors import DataError

_RENAME_EXCHANGE = 2  # linux/fs.h
_AT_FDCWD = -100


def _temp_name(path: Path, kind: str) -> Path:
    return path.with_name(f".{path.name}.{kind}-{os.getpid()}-{secrets.token_hex(4)}")


def atomic_write(path: str | os.PathLike, write: Callable[[Path], object]) -> Path:
    """Calls ``write(tmp)`` on a new empty file beside ``path``, then renames it over ``path``."""
    path = Path(path)
    if path.exists() and not path.is_file():  # /dev/stdout, a FIFO: a stream, written as it is
        write(path)
        return path
    if path.is_symlink():  # write the file it points to, not a file in place of the link
        path = path.resolve()
    tmp = _temp_name(path, "tmp")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        # O_EXCL with mode 0666: the kernel applies the umask, as for any file the user creates.
        os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
    except OSError as e:
        raise DataError(f"cannot write here ({e.strerror})", where=str(path), hint="give another output path") from None
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException as e:
        tmp.unlink(missing_ok=True)
        if isinstance(e, OSError):
            raise DataError(f"cannot write ({e.strerror})", where=str(path), hint="give another output path") from None
        raise
    return path


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _clean_leftovers(path: Path) -> None:
    """Removes the temporary folders of killed writers of ``path``; a kill between the two renames
    of a swap left the previous folder under its ``old`` name, which goes back in place."""
    for p in path.parent.glob(f".{path.name}.*-*-*"):
        kind, _, rest = p.name[len(path.name) + 2 :].partition("-")
        pid = rest.split("-", 1)[0]
        if kind not in ("new", "old") or not pid.isdigit() or _alive(int(pid)):
            continue
        if kind == "old" and not path.exists():
            os.rename(p, path)
        else:
            shutil.rmtree(p, ignore_errors=True)


def _exchange(a: Path, b: Path) -> bool:
    """Swaps two paths in one step (Linux renameat2); False where the system or file system cannot."""
    try:
        renameat2 = ctypes.CDLL(None, use_errno=True).renameat2
    except (OSError, AttributeError):
        return False
    return renameat2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0


@contextlib.contextmanager
def atomic_dir(path: str | os.PathLike, *, marker: str, what: str = "folder") -> Iterator[Path]:
    """Yields an empty folder beside ``path`` to build in; when the block ends without an exception it
    replaces ``path`` as a whole (one rename on Linux), else it is removed and ``path`` stays as it was.

    Nothing but an earlier build is ever replaced: an existing ``path`` must be empty or hold ``marker``
    (a file only this writer makes), and every entry it holds must have a namesake in the new build.
    """
    where = str(path)
    path = Path(path).resolve()
    if path.exists() and not path.is_dir():
        raise DataError(f"is not a folder, cannot write the {what} there", where=where, hint="give another -o DIR")
    if Path.cwd().resolve().is_relative_to(path):
        raise DataError(
            f"is the current folder (or holds it); the {what} replaces its folder as a whole",
            where=where,
            hint="give a subfolder, e.g. -o report",
        )
    if path.is_dir() and any(path.iterdir()) and not (path / marker).is_file():
        raise DataError(
            f"holds files that are not a {what} (no {marker}); the {what} replaces its folder as a whole",
            where=where,
            hint="give a new or empty -o DIR",
        )
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        _clean_leftovers(path)
        new = _temp_name(path, "new")
        os.mkdir(new, 0o777)  # the umask applies, as for any folder the user creates
    except OSError as e:
        raise DataError(f"cannot create the {what} ({e.strerror})", where=where, hint="give another -o DIR") from None
    try:
        yield new
        if path.is_dir():
            foreign = sorted(set(os.listdir(path)) - set(os.listdir(new)))
            if foreign:
                raise DataError(
                    f"holds {', '.join(foreign[:3])}{' ...' if len(foreign) > 3 else ''}, which the new {what} "
                    "does not write and a swap would lose; left unchanged",
                    where=where,
                    hint="move those out of the folder, or give another -o DIR",
                )
        if not path.exists():
            os.rename(new, path)
        elif not _exchange(new, path):
            old = _temp_name(path, "old")
            os.rename(path, old)
            os.rename(new, path)
            new = old
    except OSError as e:
        raise DataError(
            f"cannot write the {what} ({e.strerror})", where=str(e.filename or where), hint="give another -o DIR"
        ) from None
    finally:
        shutil.rmtree(new, ignore_errors=True)
