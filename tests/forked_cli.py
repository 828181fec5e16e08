"""``tornado ARGS`` in a process of its own, forked from a server that has already imported the CLI.

A command that could start serving, flying or a Ray cluster if a bad input slipped through runs
in a separate process with a timeout. ``python -m tornadodrone.cli`` spends about 2 s of CPU
importing (torch, scipy, numba's cache) before it refuses in a few milliseconds; a child of a
multiprocessing forkserver that preloaded the CLI starts with those imports done. The child
is still its own process: its own working folder, environment, file descriptors 0-2 and exit
status, and it is killed at the timeout.
"""

from __future__ import annotations

import multiprocessing
import os
import sys
import tempfile
from pathlib import Path

import tornadodrone.cli

# What the server imports once: the CLI, and the agent, world and scipy that fly and emulate import.
# (The server cannot import this module itself: Python 3.11's forkserver ignores the sys.path it is
# given, and tests/ is on pytest's only; a child imports it, in microseconds, from the CLI preloaded.)
PRELOAD = ["tornadodrone.cli", "tornadodrone.policy"]
_CONTEXT = multiprocessing.get_context("forkserver")
_CONTEXT.set_forkserver_preload(PRELOAD)


def _child(args: list[str], cwd: str, env: dict[str, str], out_path: str, err_path: str) -> None:
    """Run the CLI as ``python -m tornadodrone.cli ARGS`` would, with stdout and stderr into files.

    The server's ``sys.stdout`` and ``sys.stderr`` stay (the CLI's console may hold them); their file
    descriptors now lead to the files.
    """
    os.chdir(cwd)
    os.environ.clear()
    os.environ.update(env)
    for fd, path, flags in ((0, os.devnull, os.O_RDONLY), (1, out_path, os.O_WRONLY), (2, err_path, os.O_WRONLY)):
        opened = os.open(path, flags)
        os.dup2(opened, fd)
        os.close(opened)
    sys.argv = ["tornado", *args]
    code: object = 0
    try:
        tornadodrone.cli.app(prog_name="tornado")
    except SystemExit as exc:
        code = exc.code
    except BaseException:  # a traceback on stderr and exit 1, as the interpreter would
        import traceback

        traceback.print_exc()
        code = 1
    if code is not None and not isinstance(code, int):
        print(code, file=sys.stderr)
        code = 1
    for stream in {sys.stdout, sys.stderr, sys.__stdout__, sys.__stderr__}:  # the objects on fds 1 and 2
        if stream is not None:
            stream.flush()
    os._exit(code or 0)


def run(args: list[str], cwd: Path, env: dict[str, str], timeout_s: float) -> tuple[int, str, str]:
    """``tornado ARGS`` from ``cwd`` with ``env``: (exit code, stdout, stderr).

    Raises:
        TimeoutError: the command was still running after ``timeout_s`` (it is killed).
    """
    with tempfile.TemporaryDirectory(prefix="tornado-cli-") as tmp:
        out, err = Path(tmp, "stdout"), Path(tmp, "stderr")
        out.touch()
        err.touch()
        proc = _CONTEXT.Process(target=_child, args=(list(args), str(cwd), dict(env), str(out), str(err)))
        proc.start()
        proc.join(timeout_s)
        if proc.exitcode is None:
            proc.kill()
            proc.join()
            raise TimeoutError(f"tornado {' '.join(args)}: still running after {timeout_s} s")
        return proc.exitcode, out.read_text(errors="replace"), err.read_text(errors="replace")
