"""Run a ``tornado`` command in a subprocess and signal it when it prints a given line (an event, not a sleep)."""

from __future__ import annotations

import signal
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path


def default_sigint() -> None:
    """In the child before it starts: Ctrl-C's and the hang-up's defaults, which a shell's background job (a CI
    runner's ``make test &``, ``nohup``) inherits as ignored, so that the command under test installs its own
    handlers."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGHUP, signal.SIG_DFL)


def signal_on_line(args: list[str], cwd: Path, ready: Callable[[str], bool], sig: int,
                   env: dict | None = None, timeout_s: float = 120.0) -> tuple[int, str, list[str]]:  # fmt: skip
    """Start ``python -m tornadodrone.cli ARGS``, send ``sig`` once a line of its output satisfies ``ready``.

    Returns (exit code, the output after that line, its ``error:`` lines).
    """
    proc = subprocess.Popen([sys.executable, "-m", "tornadodrone.cli", *args], cwd=cwd, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, env=env, preexec_fn=default_sigint)  # fmt: skip
    try:
        for line in proc.stdout:
            if ready(line):
                break
        proc.send_signal(sig)
        rest = proc.stdout.read()
        proc.wait(timeout=timeout_s)
    finally:
        proc.kill()
    return proc.returncode, rest, [ln for ln in rest.splitlines() if ln.startswith("error:")]
