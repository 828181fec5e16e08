"""Load the run folders a report is made from. Every problem is a one-line error naming the file.

Eval, baseline and fly folders are read and validated by :mod:`tornadodrone.runfolder`; a
training run folder (``progress.csv``, ``evals.csv``) is read here.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from tornadodrone import runfolder
from tornadodrone.errors import BadInputError
from tornadodrone.profiles import MAX_TRAIN_STEPS
from tornadodrone.runfolder import ScenarioFolder as ScenarioRun

__all__ = ["EvalRun", "ReportError", "ScenarioRun", "TrainRun", "load_run"]


class ReportError(BadInputError):
    """A run folder that cannot be reported; one line naming the file."""


@dataclass
class EvalRun:
    """An eval, baseline or fly run folder: ``run.json`` plus one folder per scenario."""

    folder: Path
    kind: str
    controller: str
    scenarios: dict[str, ScenarioRun]
    name: str = ""  # unique among the runs of one report (see :func:`unique_names`); the folder's name by default
    realism: str = ""  # the realism the run flew (run.json)
    meta: dict = field(default_factory=dict)  # run.json as written: seed, episodes, ...

    def __post_init__(self) -> None:
        self.name = as_text(self.name or self.folder.name)

    @property
    def is_law(self) -> bool:
        """An eval run of an agent's guidance law alone (``tornado eval --zero-residual``)."""
        return self.kind == "eval" and self.meta.get("zero_residual") is True

    @property
    def is_ablation(self) -> bool:
        """An eval run of an agent on a changed guidance law (``tornado eval --guidance FIELD=VALUE``)."""
        return self.kind == "eval" and bool(self.meta.get("guidance_changes"))

    @property
    def action_mode(self) -> str | None:
        """An eval run's action mode as its actor file gave it (``offset``: the paper's pure-DRL
        formulation; ``residual``: on a guidance law); None for other runs or where run.json lacks it."""
        config = self.meta.get("controller_config")
        return config.get("action_mode") if self.kind == "eval" and isinstance(config, dict) else None

    @property
    def is_reference(self) -> bool:
        """A run an agent is compared with: a baseline, a law alone, or an ablation."""
        return self.kind == "baseline" or self.is_law or self.is_ablation

    @property
    def flown(self) -> str:
        """The controller as it flew: ``agent``, ``agent law alone``, ``ekf-pid with feedback_gain=1.0``."""
        law_alone = self.meta.get("zero_residual") is True  # an eval or a flight with --zero-residual
        controller = f"{self.controller} law alone" if law_alone else self.controller
        if self.meta.get("guidance_changes"):  # an ablation, or a baseline on a changed law
            changes = ", ".join(f"{k}={v}" for k, v in self.meta["guidance_changes"].items())
            controller = f"{controller} with {changes}"
        return controller

    @property
    def label(self) -> str:
        """How tables and figures name the run: its name, plus ``: controller`` (:attr:`flown`) when they differ.

        A law-alone run says so (``law: agent law alone``), a run on a changed law names the changes
        (``--guidance``). Unique among the runs of a report because the names are.
        """
        return self.name if self.name == self.flown else f"{self.name}: {self.flown}"


def unique_names(folders: list[Path]) -> list[str]:
    """Short, distinct names for run folders: the folder name, with as many parents as it takes to differ.

    ``runs/a/agent`` and ``runs/b/agent`` become ``a/agent`` and ``b/agent``; a folder given twice is
    refused by the caller, never merged.
    """
    parts = [[as_text(part) for part in Path(f).resolve().parts] for f in folders]
    for depth in range(1, max(len(p) for p in parts) + 1):
        names = ["/".join(p[-depth:]) for p in parts]
        if len(set(names)) == len(names):
            return names
    return ["/".join(p) for p in parts]


def as_text(name: str) -> str:
    """A path part as text a table can hold: bytes that are not UTF-8 (undecodable, kept by Python as
    surrogates) become U+FFFD."""
    return name.encode("utf-8", "surrogateescape").decode("utf-8", "replace")


@dataclass
class TrainRun:
    folder: Path
    progress: pd.DataFrame
    evals: pd.DataFrame | None


def _read_csv(path: Path, columns: list[str]) -> pd.DataFrame:
    """A training log (``progress.csv``, ``evals.csv``) with ``columns`` numeric: ``steps`` whole, 0 to
    :data:`~tornadodrone.profiles.MAX_TRAIN_STEPS`, the others finite or empty (no episode ended yet); raises
    :class:`ReportError`."""
    runfolder.regular_file(path)
    try:
        df = pd.read_csv(path, keep_default_na=True)
    except FileNotFoundError:
        raise ReportError(f"{path}: missing") from None
    except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise ReportError(f"{path}: not a readable CSV ({str(exc).splitlines()[0]})") from None
    missing = [c for c in columns if c not in df.columns]
    if missing:
        raise ReportError(f"{path}: missing columns {', '.join(missing)}")
    problem = runfolder.numbers_problem(df, columns)
    if problem:
        raise ReportError(f"{path}: {problem}")
    steps = df["steps"].to_numpy(float)
    if not ((steps >= 0) & (steps <= MAX_TRAIN_STEPS) & (steps == np.round(steps))).all():  # NaN fails too
        raise ReportError(f"{path}: steps must be whole numbers from 0 to {MAX_TRAIN_STEPS:.0e}")
    return df


def load_run(folder: Path) -> EvalRun | TrainRun:
    """Load an eval/baseline/fly run (``run.json``) or a training run (``progress.csv``)."""
    folder = Path(folder)
    if not folder.is_dir():
        raise ReportError(f"{folder}: not a run folder")
    if (folder / "progress.csv").exists() and not (folder / "run.json").exists():
        progress = _read_csv(folder / "progress.csv", ["steps", "mean_reward", "mean_length"])
        evals = _read_csv(folder / "evals.csv", ["steps", "mean"]) if (folder / "evals.csv").exists() else None
        return TrainRun(folder, progress, evals)
    run = runfolder.read_run(folder)
    return EvalRun(folder, run.kind, run.controller, run.scenarios, realism=run.realism, meta=run.meta)
