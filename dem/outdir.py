"""Results that appear whole or not at all.

Every command that writes a result (``milltwin dem run``, ``dem wear-campaign``, ``run``, ``surrogate
build``) checks its ``--out`` before any work (:func:`check_out`), writes into a temporary folder or file
beside the target and renames it into place only when complete (:func:`staged_dir`,
:func:`publish_files`). So a run that fails or is killed leaves the previous result as it was, and what
it had written lies in a hidden ``.NAME.partial-PID-*`` folder that nothing reads as a result.

An existing result is refused unless ``overwrite`` is given; then it is replaced whole: the new folder
takes the old one's place, so no file of the old result (an old ``spectra.csv`` or ``candidates.csv``)
stays beside the new one. An empty folder counts as no result.
"""
from __future__ import annotations

import os
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path

from milltwin.millbase.errors import InputError

_OVERWRITE_HINT = "give --overwrite to replace it whole, or another --out"


def _nearest_existing(path: Path) -> Path:
    p = path
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def _check_writable_parent(path: Path, field: str) -> None:
    parent = path.parent
    base = _nearest_existing(parent)
    if not base.is_dir():
        raise InputError(field, str(path), f"cannot be made: {base} is a file, not a folder")
    try:                                   # a real probe: permissions, read-only mounts, root alike
        probe = tempfile.mkdtemp(prefix=".milltwin-probe-", dir=base)
    except OSError as exc:
        raise InputError(field, str(path), f"cannot be written: folder {base} refuses new files ({exc.strerror})") from None
    os.rmdir(probe)


def _is_empty_dir(path: Path) -> bool:
    return path.is_dir() and not any(path.iterdir())


def check_out(path, *, kind: str = "dir", overwrite: bool = False, field: str = "--out") -> Path:
    """Check an output target before a run: ``kind`` "dir" (a result folder) or "file" (a table file).

    Refuses (InputError) a regular file where a folder is wanted and the reverse, a target whose
    nearest existing folder does not accept new files, and an existing result without ``overwrite``.
    """
    path = Path(path)
    if kind == "dir":
        if path.exists() and not path.is_dir():
            raise InputError(field, str(path), "is an existing file; give a folder for the result")
        if path.is_dir() and not _is_empty_dir(path) and not overwrite:
            raise InputError(field, str(path), f"holds a result already; {_OVERWRITE_HINT}")
    else:
        if path.is_dir():
            raise InputError(field, str(path), "is a folder; give the table file to write (.npz)")
        if path.exists() and not overwrite:
            raise InputError(field, str(path), f"exists already; {_OVERWRITE_HINT}")
    _check_writable_parent(path, field)
    return path


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def remove_stale_partials(target) -> None:
    """Remove ``.NAME.partial-PID-*`` folders beside ``target`` left by runs whose process is gone."""
    target = Path(target)
    if not target.parent.is_dir():
        return
    for p in target.parent.glob(f".{target.name}.partial-*"):
        try:
            pid = int(p.name[len(f".{target.name}.partial-"):].split("-")[0])
        except ValueError:
            continue
        if not _pid_alive(pid):
            shutil.rmtree(p, ignore_errors=True) if p.is_dir() else p.unlink(missing_ok=True)


def _replace_dir(tmp: Path, target: Path, overwrite: bool) -> None:
    """Move the finished folder ``tmp`` to ``target``; an old result moves aside first and is removed."""
    old = None
    if target.exists() or target.is_symlink():
        if _is_empty_dir(target):
            target.rmdir()
        elif overwrite and target.is_dir():
            old = Path(tempfile.mkdtemp(prefix=f".{target.name}.old-{os.getpid()}-", dir=target.parent))
            os.rename(target, old / "result")
        else:
            raise InputError("--out", str(target), f"appeared while the run was going (its result is kept in {tmp}); "
                             f"{_OVERWRITE_HINT}")
    try:
        os.rename(tmp, target)
    except OSError:
        if old is not None:                # put the previous result back
            os.rename(old / "result", target)
            old.rmdir()
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def new_partial_dir(target) -> Path:
    """A fresh hidden work folder beside ``target``, named after it and this process."""
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_partials(target)
    return Path(tempfile.mkdtemp(prefix=f".{target.name}.partial-{os.getpid()}-", dir=target.parent))


@contextmanager
def staged_dir(target, *, overwrite: bool = False, work_dir=None):
    """Yield a work folder; on a normal exit it replaces ``target`` (see the module text), on an
    exception it is removed and ``target`` stays as it was. ``work_dir``: use this folder instead of a
    fresh one, and keep it when the run fails (a wear campaign resumes from it)."""
    target = Path(target)
    tmp = Path(work_dir) if work_dir is not None else new_partial_dir(target)
    try:
        yield tmp
    except BaseException:
        if work_dir is None:
            shutil.rmtree(tmp, ignore_errors=True)
        raise
    _replace_dir(tmp, target, overwrite)


def publish_files(pairs, *, overwrite: bool = False, stale=()) -> None:
    """Rename finished temporary files into place: ``pairs`` is [(tmp, final), ...] with the main
    file last (it is what marks the result complete); ``stale`` are files of an older result that this
    one does not write, removed first (only with ``overwrite``)."""
    pairs = [(Path(a), Path(b)) for a, b in pairs]
    main = pairs[-1][1]
    if main.exists() and not overwrite:
        for a, _ in pairs:
            a.unlink(missing_ok=True)
        raise InputError("--out", str(main), f"appeared while the run was going; {_OVERWRITE_HINT}")
    if overwrite:
        for s in stale:
            Path(s).unlink(missing_ok=True)
    for a, b in pairs:                     # each rename atomic; the main file's replaces the old one at once
        os.replace(a, b)


def partial_file(final) -> Path:
    """A temporary name beside ``final`` for a file being written."""
    final = Path(final)
    return final.with_name(f".{final.name}.partial-{os.getpid()}")
