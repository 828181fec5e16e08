"""End a local Ray with the command that started it, however the command ends.

``ray.init`` starts its own processes (GCS server, raylet, agents, workers). ``ray.shutdown``
stops them on a normal exit, and Ray ties its GCS server and raylet to the driver's life, but a
SIGKILL of the driver alone left the raylet's dashboard and runtime-env agents running,
reparented to init.

So before the local Ray starts, the driver starts this module as a separate process, in its own
session (a signal to the driver's process group does not reach it), reading a pipe whose only
writer is the driver: the read sees end of file once the driver has exited by any path, the
kernel closing its end. Meanwhile the reaper notes every process that carries the driver's token
in its environment, which Ray's processes inherit from the driver (Ray rewrites their command
lines, so those cannot be matched), and at the end kills the noted ones still running. Linux
only: elsewhere (no ``/proc``) nothing is started and Ray's own shutdown is all there is.
"""

from __future__ import annotations

import os
import secrets
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

OWNER_ENV = "TORNADO_RAY_OWNER"  # its value is the token the reaper looks for
PROC = Path("/proc")
SCAN_S = 0.5  # how often the reaper notes which processes carry the token [s]
REAP_WAIT_S = 30.0  # the longest the reaper waits for the killed processes to die [s]

_writer: int | None = None  # the driver's end of the pipe, open for the driver's whole life
_token: str | None = None
_reaper: subprocess.Popen | None = None  # kept, so it is not reported as a child left running


def start_reaper() -> str | None:
    """Start the reaper for this process and put its token in ``os.environ``; once per process.

    Call it before ``ray.init`` starts a local Ray, so that Ray's processes inherit the token.
    Returns the token, or ``None`` where there is no ``/proc`` to find processes in.
    """
    global _writer, _token, _reaper
    if _token is not None:
        os.environ[OWNER_ENV] = _token
        return _token
    if not (PROC / "self" / "environ").exists():
        return None
    token = f"{os.getpid()}-{secrets.token_hex(8)}"
    reader, writer = os.pipe()  # not inheritable: Ray's own children do not hold the driver's end open
    env = {k: v for k, v in os.environ.items() if k != OWNER_ENV}  # the reaper must not match itself
    _reaper = subprocess.Popen([sys.executable, "-m", "tornadodrone.sweep.reaper", token], stdin=reader,
                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env,
                     start_new_session=True)  # fmt: skip
    os.close(reader)
    _writer, _token = writer, token
    os.environ[OWNER_ENV] = token
    return token


def _stat(pid: int) -> tuple[str, int] | None:
    """The process's state letter and start time in clock ticks since boot (``/proc/PID/stat``), or None if gone."""
    try:
        text = (PROC / str(pid) / "stat").read_text()
    except OSError:
        return None
    fields = text.rsplit(")", 1)[1].split()  # after the command name, which may hold spaces
    return fields[0], int(fields[19])


def alive(pid: int, started: int) -> bool:
    """Whether ``pid`` still names the process started at ``started`` and it has not yet died (a zombie has)."""
    stat = _stat(pid)
    return stat is not None and stat[1] == started and stat[0] not in "ZX"


def processes_with_env(name: str, value: str) -> dict[int, int]:
    """``{pid: start time}`` of the processes whose environment holds ``name=value`` (not this one)."""
    needle = f"{name}={value}".encode()
    found = {}
    for entry in PROC.iterdir():
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            environ = (entry / "environ").read_bytes()
        except OSError:  # gone, or another user's
            continue
        if needle in environ.split(b"\0") and (stat := _stat(int(entry.name))) is not None:
            found[int(entry.name)] = stat[1]
    return found


def reap(known: dict[int, int], wait_s: float = REAP_WAIT_S) -> int:
    """SIGKILL each process of ``{pid: start time}`` that still runs, and wait until they have died.

    A killed process takes a moment to die (its memory is freed first); the reaper returns once none
    is left, so its exit means that the command's Ray is gone. Returns how many it killed.
    """
    killed = []
    for pid, started in known.items():
        if not alive(pid, started):
            continue  # gone, or the pid now names another process
        try:
            os.kill(pid, signal.SIGKILL)
            killed.append(pid)
        except ProcessLookupError:
            pass
    end = time.monotonic() + wait_s
    while time.monotonic() < end and any(alive(pid, known[pid]) for pid in killed):
        time.sleep(0.02)
    return len(killed)


def main(token: str, scan_s: float = SCAN_S) -> None:
    """Note the marked processes every ``scan_s`` until the driver's end of the pipe closes, then kill them.

    They are noted while the driver lives: measured here, the agents' environments no longer
    showed the token once the driver had been killed.
    """
    known: dict[int, int] = {}
    while True:
        known.update(processes_with_env(OWNER_ENV, token))
        ready, _, _ = select.select([sys.stdin.buffer], [], [], scan_s)
        if ready and not os.read(sys.stdin.fileno(), 4096):  # end of file: the driver is gone
            break
    known.update(processes_with_env(OWNER_ENV, token))
    reap(known)


if __name__ == "__main__":
    main(sys.argv[1])
