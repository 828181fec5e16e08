"""The sweep profile (``profiles/sweep/*.yaml``): what ``tornado sweep`` trains, and how many.

Validated before anything starts: unknown keys, non-finite numbers, parameters that are not
fields of the training profile, and values the training profile would reject are each one
:class:`SweepProfileError` line naming the file and the field (exit 2).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import Field, ValidationError, field_validator, model_validator

from tornadodrone.errors import BadInputError
from tornadodrone.profiles import (
    MAX_TRAIN_STEPS,
    SEED_MAX,
    Profile,
    ProfileError,
    StrictModel,
    load_profile,
    parse_profile,
    read_yaml_file,
    resolve_profile,
)


class SweepProfileError(BadInputError):
    """A sweep profile that cannot run; one line naming the file and field."""


Value = float | int | str | bool


class Param(StrictModel):
    """One searched parameter: exactly one of ``grid``, ``choice``, ``uniform``, ``loguniform``, ``randint``."""

    grid: list[Value] | None = Field(None, min_length=1, description="every value, crossed with the rest")
    choice: list[Value] | None = Field(None, min_length=1, description="sampled from these values")
    uniform: tuple[float, float] | None = Field(None, description="sampled uniformly in [low, high]")
    loguniform: tuple[float, float] | None = Field(None, description="sampled log-uniformly in [low, high], low > 0")
    randint: tuple[int, int] | None = Field(None, description="an integer in [low, high)")

    @model_validator(mode="after")
    def _one_kind(self) -> Param:
        kinds = [k for k in ("grid", "choice", "uniform", "loguniform", "randint") if getattr(self, k) is not None]
        if len(kinds) != 1:
            raise ValueError(f"give exactly one of grid, choice, uniform, loguniform, randint (got {kinds or 'none'})")
        rng = self.uniform or self.loguniform or self.randint
        if rng is not None and not rng[0] < rng[1]:
            raise ValueError(f"{kinds[0]}: low must be below high, got {list(rng)}")
        if self.loguniform is not None and self.loguniform[0] <= 0:
            raise ValueError("loguniform: low must be > 0")
        return self

    @property
    def kind(self) -> str:
        return next(k for k in ("grid", "choice", "uniform", "loguniform", "randint") if getattr(self, k) is not None)

    def extremes(self) -> list[Any]:
        """Values a training profile must accept: every listed value, or the range's ends."""
        value = getattr(self, self.kind)
        if self.kind == "randint":
            return [value[0], value[1] - 1]
        return list(value)


class SearchConfig(StrictModel):
    """How trials are drawn."""

    method: Literal["grid", "optuna"] = Field(
        "grid", description="grid: every seed x every grid value; optuna: Tune's OptunaSearch (TPE), `trials` trials"
    )
    trials: int = Field(1, gt=0, description="optuna: the trial budget; grid: repeats of the whole grid")
    space: dict[str, Param] = Field(
        {}, description="dotted training-profile field (train.learning_rate) -> its values or distribution"
    )


class ResourcesConfig(StrictModel):
    """What one trial takes (Ray schedules as many trials at once as the CPUs allow)."""

    cpus: float = Field(1.0, gt=0, description="Ray CPUs reserved per trial")
    torch_threads: int = Field(
        1, gt=0, le=1024, description="torch threads in each trial (overrides train.torch_threads)"
    )
    max_concurrent: int | None = Field(None, gt=0, description="at most this many trials at once (default: CPUs allow)")


class EarlyStopConfig(StrictModel):
    """ASHA: stop trials whose evaluation score trails the others' at the same step count."""

    grace_steps: int = Field(..., gt=0, description="no trial is stopped before this many training steps")
    reduction_factor: float = Field(3.0, gt=1, description="keep about 1/reduction_factor at each rung")


class SweepProfile(StrictModel):
    """A whole sweep profile file."""

    name: str = Field("sweep", description="used in the default output folder")
    base: str = Field(..., description="training profile, relative to this file's folder or the working directory")
    steps: int | None = Field(None, gt=0, le=MAX_TRAIN_STEPS,
                              description="training steps per trial (default: the base profile's)")  # fmt: skip
    seeds: list[Annotated[int, Field(ge=0, le=SEED_MAX)]] = Field(
        [1], min_length=1, max_length=1000, description="training seeds; grid: every one, optuna: one only"
    )
    search: SearchConfig = SearchConfig()
    resources: ResourcesConfig = ResourcesConfig()
    metric: Literal["score"] = Field(
        "score", description="evaluation success (mean over eval scenarios), ties broken by the smaller offset"
    )
    early_stop: EarlyStopConfig | None = Field(None, description="ASHA early stopping; absent = every trial runs out")

    @field_validator("seeds")
    @classmethod
    def _distinct(cls, seeds: list[int]) -> list[int]:
        if len(set(seeds)) != len(seeds):
            raise ValueError("seeds must be distinct")
        return seeds

    @model_validator(mode="after")
    def _methods(self) -> SweepProfile:
        if "seed" in self.search.space:
            raise ValueError("search.space.seed: the training seeds are `seeds`, not a searched parameter")
        for name, param in self.search.space.items():
            if param.kind == "grid" and len({repr(v) for v in param.grid}) != len(param.grid):
                raise ValueError(f"search.space.{name}.grid: a value listed twice would train the same trial twice")
            if self.search.method == "grid" and param.kind != "grid":
                raise ValueError(f"search.space.{name}: {param.kind} draws at random, which search.method grid does "
                                 "not search; list the values with grid, or use method optuna")  # fmt: skip
        if self.search.method == "optuna":
            if len(self.seeds) != 1:
                raise ValueError("search.method optuna takes one seed (confirm the best trial with a grid over seeds)")
            if any(p.kind == "grid" for p in self.search.space.values()):
                raise ValueError("search.method optuna cannot search a grid: use choice")
            if not self.search.space:
                raise ValueError("search.method optuna needs a search.space")
        return self


def _finite(data: Any, where: str = "") -> str | None:
    """The dotted path of the first NaN or infinite number in ``data``, else None."""
    if isinstance(data, float) and not math.isfinite(data):
        return where or "(top level)"
    if isinstance(data, dict):
        items = data.items()
    elif isinstance(data, list | tuple):
        items = enumerate(data)
    else:
        return None
    for k, v in items:
        bad = _finite(v, f"{where}.{k}" if where else str(k))
        if bad:
            return bad
    return None


def set_path(data: dict, dotted: str, value: Any) -> None:
    """Set ``data[a][b][c] = value`` for ``dotted = "a.b.c"``, creating empty sections."""
    *head, last = dotted.split(".")
    for key in head:
        data = data.setdefault(key, {})
        if not isinstance(data, dict):
            raise KeyError(dotted)
    data[last] = value


def trial_profile(base: Profile, params: dict[str, Any], seed: int, steps: int | None, torch_threads: int,
                  source: str = "<sweep>") -> Profile:  # fmt: skip
    """The training profile of one trial: ``base`` with ``params`` (dotted paths), seed and threads."""
    data = base.model_dump(mode="json")
    for dotted, value in params.items():
        set_path(data, dotted, value)
    data["seed"] = seed
    data["train"]["torch_threads"] = torch_threads
    if steps is not None:
        data["train"]["steps"] = steps
    return parse_profile(data, source)


def _known(base: Profile, dotted: str) -> bool:
    node: Any = base.model_dump(mode="json")
    for key in dotted.split("."):
        if not isinstance(node, dict) or key not in node:
            return False
        node = node[key]
    return True


def resolve_base(profile: SweepProfile, source: Path) -> Path:
    """The base training profile's path: beside the sweep profile, else from the working directory,
    else a training profile id (``tornado``: ``profiles/train/tornado.yaml`` or the packaged copy)."""
    beside = source.parent / profile.base
    return beside if beside.is_file() else Path(resolve_profile(profile.base, "train"))  # a path, else an id


def parse_sweep_profile(data: Any, source: str | Path) -> tuple[SweepProfile, Profile]:
    """Validate a sweep mapping and its base profile; return both. Raise :class:`SweepProfileError`."""
    source = Path(source)
    if not isinstance(data, dict):
        raise SweepProfileError(f"{source}: expected a mapping at the top level")
    bad = _finite(data)
    if bad:
        raise SweepProfileError(f"{source}: {bad}: must be a finite number")
    try:
        prof = SweepProfile.model_validate(data)
    except ValidationError as exc:
        err = exc.errors()[0]
        where = ".".join(str(p) for p in err["loc"] if not str(p).startswith("function-")) or "(top level)"
        raise SweepProfileError(f"{source}: {where}: {err['msg'].removeprefix('Value error, ')}") from None
    try:
        base = load_profile(resolve_base(prof, source))
    except ProfileError as exc:
        raise SweepProfileError(f"{source}: base: {exc}") from None
    for dotted, param in prof.search.space.items():
        if not _known(base, dotted):
            raise SweepProfileError(f"{source}: search.space.{dotted}: not a field of the training profile")
        for value in param.extremes():
            try:
                trial_profile(base, {dotted: value}, prof.seeds[0], prof.steps, prof.resources.torch_threads)
            except ProfileError as exc:
                msg = str(exc).split(": ", 1)[1]
                raise SweepProfileError(f"{source}: search.space.{dotted}: value {value!r} rejected ({msg})") from None
    return prof, base


def load_sweep_profile(path: str | Path) -> tuple[SweepProfile, Profile]:
    """Read and validate a sweep profile (a file, or an id: ``seeds`` is ``profiles/sweep/seeds.yaml``,
    else the packaged copy) and its base training profile."""
    try:
        path = Path(resolve_profile(path, "sweep"))
        data = read_yaml_file(path, "sweep profile")  # the profile reader's limits: no aliases, UTF-8, 1 MiB
    except ProfileError as exc:
        raise SweepProfileError(str(exc)) from None
    return parse_sweep_profile(data, path)
