"""Write outputs so that an interrupted or failed run never leaves them half-written.

:func:`atomic_dir` builds a folder in a temporary sibling and swaps it in only when complete;
:func:`atomic_file` does the same for one file.  Used by the generator (``generated/``), the
simulator (``build/``) and the reports (``reports/``).

Nothing outside ``target``'s folder is written or deleted (docs/trust.md): a ``target`` that is
itself a symbolic link is refused (the link is neither followed nor replaced); symbolic links
inside a previous output are removed as links, never followed (``shutil.rmtree`` does not follow
them); the folders above ``target`` are the caller's path and are followed as given.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import errno
import fcntl
import os
import shutil
import tempfile
from pathlib import Path
from typing import Iterator, Mapping

__all__ = ["atomic_dir", "atomic_file", "write_files"]


def _umask() -> int:
    """The process's umask, read without changing it (os.umask would set it for a moment, under
    any thread or child process started meanwhile); Linux's /proc, else that fallback."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _remove(path: Path) -> None:
    """Remove a stale temporary: a link or file is unlinked (not followed), a folder removed."""
    if path.is_symlink() or not path.is_dir():
        with contextlib.suppress(FileNotFoundError):
            path.unlink()
    else:
        shutil.rmtree(path, ignore_errors=True)


def _refuse_link(target: Path) -> None:
    if target.is_symlink():
        raise OSError(
            errno.ELOOP,
            "is a symbolic link: outputs are written only as real files and folders (give the path it points to)",
            str(target),
        )


def _exchange(a: Path, b: Path) -> bool:
    """Atomically swap two paths with renameat2(RENAME_EXCHANGE) where the OS has it."""
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):
        return False
    AT_FDCWD, RENAME_EXCHANGE = -100, 2
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    return bool(fn(AT_FDCWD, os.fsencode(a), AT_FDCWD, os.fsencode(b), RENAME_EXCHANGE) == 0)


@contextlib.contextmanager
def atomic_dir(target: Path | str) -> Iterator[Path]:
    """Yield an empty temporary folder beside ``target``; on success it replaces ``target``.

    On an exception (or a kill) the previous ``target`` is left as it was; stray temporary
    folders (``.NAME.tmp-*``) are removed by the next run.
    """
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    for stale in target.parent.glob(f".{target.name}.tmp-*"):
        _remove(stale)
    _refuse_link(target)
    if target.exists() and not target.is_dir():
        raise NotADirectoryError(errno.ENOTDIR, "exists and is not a folder", str(target))
    made = Path(tempfile.mkdtemp(prefix=f".{target.name}.tmp-", dir=target.parent))
    tmp: Path | None = made  # what is left to remove at the end
    try:
        yield made
        made.chmod(0o777 & ~_umask())  # mkdtemp makes it 0700; the output gets the usual mode
        if target.exists():
            if not _exchange(made, target):
                old = target.with_name(f".{target.name}.tmp-old")
                os.rename(target, old)
                os.rename(made, target)
                tmp = old
        else:
            os.rename(made, target)
            tmp = None
    finally:
        if tmp is not None and os.path.lexists(tmp):
            _remove(tmp)


def write_files(files: Mapping[str, str], target: Path | str) -> None:
    """Write ``{name: text}`` as the folder ``target``, atomically."""
    with atomic_dir(target) as tmp:
        for name, text in files.items():
            (tmp / name).write_text(text)


@contextlib.contextmanager
def atomic_file(target: Path | str) -> Iterator[Path]:
    """Yield a temporary path beside ``target``; on success it replaces ``target``."""
    target = Path(target)
    _refuse_link(target)
    if target.is_dir():
        raise IsADirectoryError(errno.EISDIR, "is a folder, not a file", str(target))
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes it 0600; the output gets the usual mode
        os.replace(tmp, target)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


@contextlib.contextmanager
def exclusive(lock_file: Path | str) -> Iterator[None]:
    """Hold an exclusive lock on ``lock_file`` (created if missing) for the block: one process
    at a time builds what several may ask for (parallel tests, two shells); the others wait,
    then find it built."""
    with open(lock_file, "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        yield
