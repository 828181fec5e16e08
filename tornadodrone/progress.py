"""Progress for the CLI: rich bars on a terminal, plain lines in logs and pipes, nothing with --quiet.

Every reporter has rich's ``add_task`` / ``update`` / context-manager interface, so a command
writes its progress code once.
"""

from __future__ import annotations

import sys
import time
from contextlib import AbstractContextManager
from typing import Any, TextIO

from rich.console import Console
from rich.progress import Progress, ProgressColumn


class PlainProgress(AbstractContextManager):
    """One line per task at every ``every_frac`` of its total and when it completes (stderr)."""

    def __init__(self, stream: TextIO | None = None, every_frac: float = 0.1) -> None:
        self.stream = stream
        self.every_frac = every_frac
        self.tasks: dict[int, dict[str, Any]] = {}

    def __exit__(self, *exc: object) -> None:
        return None

    def add_task(self, description: str, total: float | None = None, **fields: Any) -> int:
        task_id = len(self.tasks)
        self.tasks[task_id] = {"description": description, "total": total, "completed": 0, "next": 0.0,
                               "t0": time.perf_counter(), "fields": fields}  # fmt: skip
        return task_id

    def update(self, task_id: int, completed: float | None = None, total: float | None = None, **fields: Any) -> None:
        task = self.tasks[task_id]
        task["fields"].update(fields)
        if total is not None:
            task["total"] = total
        if completed is None or completed == task["completed"]:
            return
        task["completed"] = completed
        total = task["total"] or 0
        frac = completed / total if total else 0.0
        if frac >= 1.0 or frac >= task["next"] + self.every_frac:
            task["next"] = frac - frac % self.every_frac
            self._line(task)

    def _line(self, task: dict[str, Any]) -> None:
        info = task["fields"].get("info", "")
        done = task["completed"] >= (task["total"] or 0)
        wall = time.perf_counter() - task["t0"]
        unit = task["fields"].get("unit", "steps")
        text = f"{task['description']}: {task['completed']:,.0f}/{task['total']:,.0f} {unit}{' done' if done else ''}"
        print(f"{text}  {info}  ({wall:.1f} s)".replace("    ", "  "), file=self.stream or sys.stderr, flush=True)


class NullProgress(PlainProgress):
    """Reports nothing (``--quiet``)."""

    def _line(self, task: dict[str, Any]) -> None:
        pass


def make_progress(console: Console, *columns: ProgressColumn, quiet: bool = False, transient: bool = False):
    """Rich bars when ``console`` is a terminal, else :class:`PlainProgress`; :class:`NullProgress` if quiet."""
    if quiet:
        return NullProgress()
    if console.is_terminal:
        return Progress(*columns, console=console, transient=transient)
    return PlainProgress()
