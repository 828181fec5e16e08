"""One error family and the exit codes of every ``tornado`` command.

Library code raises a :class:`TornadoError` subclass; the CLI catches the base class once,
prints its one-line message and exits with its :attr:`TornadoError.exit_code`.
"""

from __future__ import annotations

import contextlib
import errno
import os
import signal
from collections.abc import Iterator
from contextlib import contextmanager
from enum import IntEnum
from pathlib import Path


class ExitCode(IntEnum):
    """Exit codes of ``tornado`` (tabled in docs/cli.md; a flight's codes are its outcome)."""

    OK = 0  # success; for a flight: touched down on the pad
    FLIGHT_ENDED = 1  # a flight ended without landing on the pad (time limit)
    BAD_INPUT = 2  # a profile, policy, run folder, path or option is wrong
    CONNECT = 3  # no Crazyflie answered, or the link could not be opened (port in use, bad URI)
    BATTERY = 4  # battery below the take-off limit
    LINK_LOST = 5  # the Crazyflie went silent in flight
    MOCAP_LOST = 6  # motion capture stale or missing
    GEOFENCE = 7  # left the geofence (or a start outside it)
    TILT = 8  # tilt beyond the safety limit
    EMERGENCY_STOP = 9  # emergency stop
    OUTPUT = 74  # output failed: disk full, file-size limit, stdout full or closed (sysexits EX_IOERR)
    INTERRUPTED = 130  # Ctrl-C / SIGTERM: landed


class TornadoError(Exception):
    """Base of every error the CLI reports as one line; carries the exit code."""

    exit_code: ExitCode = ExitCode.BAD_INPUT

    def __init__(self, message: str, exit_code: ExitCode | int | None = None) -> None:
        super().__init__(message)
        if exit_code is not None:
            self.exit_code = ExitCode(exit_code)


class BadInputError(TornadoError, ValueError):
    """A file, folder, option or value given by the user is wrong (exit 2)."""


class MissingExtraError(BadInputError):
    """An optional dependency (a pip extra) is not installed (exit 2); the message names the install command."""


class Interrupted(TornadoError):
    """Ctrl-C or SIGTERM (exit 130), raised once what the command holds is kept; the message says where."""

    exit_code = ExitCode.INTERRUPTED


INTERRUPT_SIGNALS = tuple(getattr(signal, n) for n in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, n))


def raise_interrupt(signum: int, frame: object) -> None:
    """A signal handler that ends the command as Ctrl-C does (a ``KeyboardInterrupt``: ``finally`` blocks run).

    One signal ends the command: from the first on, SIGINT, SIGTERM and SIGHUP are ignored while it winds down, so a
    second one (an impatient Ctrl-C, a supervisor's repeated SIGTERM) cannot cut short the writing of what
    finished, nor kill the process with 143 after its handler is gone.
    """
    for sig in INTERRUPT_SIGNALS:  # a no-op, not SIG_IGN: a signal already pending would then
        signal.signal(sig, _ignore_signal)  # print CPython's "ignored due to race condition" traceback
    raise KeyboardInterrupt


def _ignore_signal(signum: int, frame: object) -> None:
    """The handler after :func:`raise_interrupt` fired: the command is already ending."""


def refuse_special_file(path: str | Path) -> None:
    """Raise :class:`BadInputError` if ``path`` exists as a named pipe, a socket or a device: opening one to read
    or write waits for the other end, so a command would hang rather than fail (a folder or a missing path is
    left to the caller)."""
    p = Path(path)
    if p.exists() and not p.is_file() and not p.is_dir():
        raise BadInputError(f"{p}: not a regular file (a pipe or a device)")


def why_not_a_file(path: str | Path, missing: str) -> str:
    """Why ``path`` cannot be read as a file: not a regular file (a folder, a pipe), a loop of symbolic links, a
    link to nothing, or ``missing``."""
    try:
        os.stat(path)
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            return "a loop of symbolic links"
        if os.path.islink(path):
            return f"a symbolic link to {os.readlink(path)}, which does not exist"
        return missing
    return "not a regular file"


@contextmanager
def writing(path: str | Path) -> Iterator[None]:
    """Name ``path`` in an ``OSError`` raised inside (a full disk or a file-size limit names no file by itself)."""
    try:
        yield
    except OSError as exc:
        if exc.filename is None:
            exc.filename = str(path)
        raise


FULL_DISK_ERRNOS = (errno.ENOSPC, errno.EFBIG, errno.EDQUOT)  # a write that found no room: the output failed


@contextmanager
def written_whole(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path`` to write, and rename it over ``path`` once the block ends: a full
    disk (or any failure) leaves no cut file where ``path`` is, nor destroys an earlier one.

    The temporary file keeps ``path``'s suffix (writers that pick a format by it). On a failure it is removed;
    an ``OSError`` about it, or naming no file, is raised again naming ``path``, the file that could not be
    written (one about another file, a copy's source, keeps its own name).
    """
    path = Path(path)
    tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException as exc:
        with contextlib.suppress(OSError):  # a parent that is a file fails the unlink too
            tmp.unlink(missing_ok=True)
        if isinstance(exc, OSError) and exc.filename in (None, str(tmp)):
            raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from None
        raise
