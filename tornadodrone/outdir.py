"""Output folders: refuse to mix a new run into an old one, and find an unwritable path before the work.

Every command that writes a folder (``eval``, ``baseline``, ``report``, ``train``) calls
:func:`prepare_output_folder` before it starts, so that a path that is a file, read-only or too
long is one line (exit 2) and never a traceback after minutes of work.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
from collections.abc import Iterable
from pathlib import Path

from tornadodrone import jsonfile
from tornadodrone.errors import BadInputError


def _why(exc: OSError) -> str:
    return exc.strerror or type(exc).__name__


MANIFEST = ".tornado-output.json"  # the names a command wrote into its output folder; --force removes only those
LOCK = ".tornado.lock"  # held (flock) by the command writing the folder, until it exits
_held: dict[Path, int] = {}  # folder -> open lock descriptor, for this process's lifetime


def lock_folder(path: Path) -> None:
    """Hold ``path``'s lock for the rest of this process, or raise :class:`BadInputError` if another holds it.

    Two commands writing one folder (two ``train --resume`` of a run, a second ``baseline --force``
    into an ``--out`` that another is still writing) would corrupt each other's files. The lock is
    an advisory ``flock`` on ``path/.tornado.lock``: the kernel drops it when the holder exits,
    even by SIGKILL, so a killed command never leaves a stale lock.
    """
    path = Path(path)
    key = path.resolve()
    if key in _held:
        return
    try:
        import fcntl
    except ImportError:  # not POSIX: no lock
        return
    try:
        fd = os.open(path / LOCK, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as exc:
        raise BadInputError(f"{path}: cannot create its lock file ({_why(exc)})") from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        holder = os.pread(fd, 32, 0).decode("ascii", "replace").strip() or "?"
        os.close(fd)
        raise BadInputError(f"{path}: another tornado command (pid {holder}) is writing this folder; "
                            "wait for it to finish or choose another --out") from None  # fmt: skip
    os.ftruncate(fd, 0)
    os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
    _held[key] = fd


def is_run_entry(entry: Path) -> bool:
    """Whether ``entry`` looks like part of an eval, baseline or fly run: ``run.json`` or a scenario folder."""
    if entry.name == "run.json":
        return True
    return entry.is_dir() and any((entry / f).exists() for f in ("episodes.csv", "summary.json", "traces.npz"))


def run_entries(scenario_dirs: Iterable[str]) -> list[str]:
    """What ``eval`` and ``baseline`` write into a run folder: ``run.json`` and one folder per scenario."""
    return ["run.json", *scenario_dirs]


def refuse_output_over_inputs(out: Path, inputs: Iterable[Path], option: str = "--out") -> None:
    """Raise :class:`BadInputError` when ``out`` is one of ``inputs``, holds one, or lies inside an eval, baseline
    or fly run (a ``run.json``): with ``--force`` the folder's manifest would name the input's own files (an
    eval's ``run.json`` and scenario folders) for removal, and without it the output would mix into the input. A
    report inside a sweep or training folder is allowed."""
    target = Path(out).resolve()
    for folder in inputs:
        src = Path(folder).resolve()
        inside_a_run = src in target.parents and (src / "run.json").is_file()  # into its scenario folders
        if src == target or target in src.parents or inside_a_run:
            how = "is" if src == target else "holds" if target in src.parents else "lies inside"
            raise BadInputError(f"{option} {out}: {how} the input folder {folder}; choose another {option}")


def _recorded(path: Path) -> set[str]:
    """The entry names the folder's manifest lists (empty when there is none or it is not ours)."""
    if not (path / MANIFEST).is_file():  # a FIFO would block the read; a folder is not ours either
        return set()
    try:
        data = jsonfile.loads((path / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError, RecursionError):
        return set()
    names = data.get("entries") if isinstance(data, dict) else None
    if not isinstance(names, list):
        return set()
    return {n for n in names if isinstance(n, str) and n not in ("", ".", "..") and "/" not in n and "\\" not in n}


def release_folders() -> None:
    """Drop every folder lock this process holds (a command's end; exiting drops them too)."""
    while _held:
        _, fd = _held.popitem()
        os.close(fd)


def prepare_output_folder(
    path: Path, force: bool = False, owned: Iterable[str] | None = None, advice: str = "pass --force"
) -> Path:
    """Make ``path`` an empty-enough, writable folder, or raise :class:`BadInputError` naming it.

    Args:
        path: the output folder; created with its parents when missing.
        force: a folder that already holds files is accepted. Only what an earlier command recorded in
            the folder's manifest (:data:`MANIFEST`) is removed first, so no scenario of an old run
            survives into the new one; anything else (the user's own files) is left alone, and an
            entry the new output would overwrite that no manifest lists is refused, before anything
            is removed.
        owned: the names of the entries this command writes directly under ``path``; recorded in the
            manifest. None: nothing is recorded or removed.
        advice: what the refusal of a non-empty folder tells the user to do.
    """
    path = Path(path)
    owned = list(owned) if owned is not None else None
    made, had_lock = not path.exists(), (path / LOCK).exists()
    try:
        return _prepare(path, force, owned, advice)
    except BadInputError:  # refused: the folder is left as it was, with no lock file of ours in it
        if not had_lock and (path / LOCK).exists():
            _unlock(path)
            with contextlib.suppress(OSError):
                (path / LOCK).unlink()
        if made:
            with contextlib.suppress(OSError):
                path.rmdir()
        raise


def _unlock(path: Path) -> None:
    fd = _held.pop(path.resolve(), None)
    if fd is not None:
        os.close(fd)


def _prepare(path: Path, force: bool, owned: list[str] | None, advice: str) -> Path:
    try:
        if path.exists() and not path.is_dir():
            raise BadInputError(f"{path}: exists and is not a folder")
        path.mkdir(parents=True, exist_ok=True)  # a new folder is empty: nothing below refuses it
        lock_folder(path)
        if any(e.name not in (LOCK, MANIFEST) for e in path.iterdir()):
            if not force:
                raise BadInputError(f"{path}: already holds files ({advice}, or choose another --out)")
            if owned is not None:
                old = _recorded(path)
                for name in owned:
                    entry = path / name
                    if name not in old and (entry.exists() or entry.is_symlink()):
                        raise BadInputError(f"{entry}: not written here by tornado (no record in {MANIFEST}); "
                                            "move it away or choose another --out")  # fmt: skip
                for name in sorted(old):
                    entry = path / name
                    if entry.is_dir() and not entry.is_symlink():
                        shutil.rmtree(entry)
                    elif entry.exists() or entry.is_symlink():
                        entry.unlink()
        manifest = path / MANIFEST
        if owned is not None and (manifest.is_symlink() or (manifest.exists() and not manifest.is_file())):
            raise BadInputError(f"{manifest}: not a regular file (a FIFO, folder or link would block or redirect "
                                "the write); move it away or choose another --out")  # fmt: skip
        if owned is not None:
            (path / MANIFEST).write_text(json.dumps({"entries": owned}, indent=1) + "\n", encoding="utf-8")
    except OSError as exc:
        raise BadInputError(f"{path}: cannot create or clear the folder ({_why(exc)})") from None
    try:
        fd, probe = tempfile.mkstemp(dir=path, prefix=".write-test-")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise BadInputError(f"{path}: cannot write there ({_why(exc)})") from None
    return path
