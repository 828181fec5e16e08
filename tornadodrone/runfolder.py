"""The run folder of ``tornado eval``, ``baseline`` and ``fly``: its schema, one writer, one validating reader.

Layout (``RUN`` is the folder given with ``--out``)::

    RUN/run.json                 what ran (RUN_FIELDS), schema_version SCHEMA_VERSION
    RUN/<scenario>/profile.yaml  the resolved profile, as the controller flew it
    RUN/<scenario>/episodes.csv  one row per episode, EPISODE_COLUMNS in that order
    RUN/<scenario>/traces.npz    per-step arrays, TRACE_KEYS
    RUN/<scenario>/summary.json  the metrics of ``evaluation.metrics.summarize`` and the controller

``<scenario>`` is the scenario name in lower case. Every JSON file is strict JSON: a value
that is not a finite number (NaN, inf) is written as ``null``.

The reader checks what a report relies on: run.json names the scenarios and, per scenario,
the episode count; episodes.csv has every column, one row per episode and numbers where
numbers belong; traces.npz has every key with its shape. A folder that fails raises
:class:`RunFolderError`, one line naming the file.
"""

from __future__ import annotations

import contextlib
import csv
import json
import math
import os
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from tornadodrone import jsonfile
from tornadodrone.errors import BadInputError, writing
from tornadodrone.profiles import Profile, dump_profile

SCHEMA_VERSION = 1

# episodes.csv: column -> unit and meaning (the order is the file's).
EPISODE_COLUMNS: dict[str, str] = {
    "episode": "index of the episode in the run",
    "seed": "episode seed (uint64)",
    "outcome": "success, crash or timeout",
    "crash": "what crashed (a Crash name, lower case), empty unless outcome is crash",
    "touchdown_offset_cm": "[cm] horizontal distance from the pad centre at touchdown; empty if none",
    "rest_offset_cm": "[cm] the same once at rest, at the end of a successful landing's dwell; empty if none",
    "touchdown_speed_mps": "[m/s] drone-vs-pad speed at touchdown",
    "touchdown_vz_mps": "[m/s] drone-vs-pad vertical velocity at touchdown",
    "touchdown_tilt_deg": "[deg] drone tilt at touchdown",
    "time_to_land_s": "[s] episode time of the touchdown",
    "velocity_correlation": "[1] Pearson correlation of drone and pad velocity while active",
    "velocity_snap_mps": "[m/s] largest change of the drone velocity over metrics.SNAP_WINDOW_S",
    "wind_fraction": "[1] fraction of active steps with wind force above metrics.WIND_THRESHOLD_N",
}
TEXT_COLUMNS = ("outcome", "crash")
# What a measured value can be (inclusive, up to rounding); a value outside is not a measurement of an episode.
VALUE_RANGES: dict[str, tuple[float, float]] = {
    "touchdown_offset_cm": (0.0, 1e5),  # a distance; 1 km is no arena's
    "rest_offset_cm": (0.0, 1e5),
    "touchdown_speed_mps": (0.0, 1e3),
    "touchdown_vz_mps": (-1e3, 1e3),
    "touchdown_tilt_deg": (0.0, 180.0),
    "time_to_land_s": (0.0, 1e6),
    "velocity_correlation": (-1.0, 1.0),
    "velocity_snap_mps": (0.0, 1e3),
    "wind_fraction": (0.0, 1.0),
}
# Columns a run folder written before they existed may lack: read as empty.
OPTIONAL_COLUMNS = ("rest_offset_cm",)
OUTCOMES = ("success", "crash", "timeout")

# traces.npz: key -> (shape, dtype, unit). T: recorded policy steps; n: episodes.
TRACE_KEYS: dict[str, tuple[str, str, str]] = {
    "drone_pos": ("(T, n, 3)", "float32", "[m, world] drone position"),
    "drone_vel": ("(T, n, 3)", "float32", "[m/s, world] drone velocity"),
    "pad_pos": ("(T, n, 3)", "float32", "[m, world] pad-top centre"),
    "pad_vel": ("(T, n, 3)", "float32", "[m/s, world] pad velocity"),
    "target": ("(T, n, 3)", "float32", "[m, world] the PID target the controller sent"),
    "wind_force": ("(T, n, 3)", "float32", "[N, world] wind force on the drone"),
    "active": ("(T, n)", "bool", "the episode was running at that step"),
    "t_s": ("(T,)", "float64", "[s] episode time of the step"),
}
MAX_TRACE_S = 1e5  # an episode or a flight lasts at most an hour (profiles: MAX_DURATION_S); t_s beyond is not time
VECTOR_TRACES = tuple(k for k, (shape, _, _) in TRACE_KEYS.items() if shape == "(T, n, 3)")

# run.json: field -> meaning (``extra`` fields of a command, e.g. ``policy``, may follow).
RUN_FIELDS: dict[str, str] = {
    "schema_version": f"this module's SCHEMA_VERSION ({SCHEMA_VERSION})",
    "kind": "eval, baseline or fly",
    "controller": "name of the controller that ran (agent, ekf-pid, ...)",
    "controller_config": "what the controller flew with (the agent: action scale, policy rate, observation)",
    "realism": "the realism flown (a name of profiles/realism/), or one per scenario: {name: realism}",
    "scenarios": "scenario names, in run order; each has the folder <name lower case>",
    "episodes": "episode count per scenario: {name: n}",
    "seed": "the evaluation seed actually used",
}


class RunFolderError(BadInputError):
    """A run folder that cannot be read or written; one line naming the file."""


MAX_SCENARIO_NAME = 100


RUN_LEVEL_FILES = ("run.json",)  # beside the scenario folders; a scenario's folder may not take their names


def scenario_name_problem(name: object) -> str | None:
    """Why ``name`` cannot name a scenario folder (a path part, a control character, too long), or None.

    A scenario's name becomes a folder and file names (figures, GIFs) under the run and the report:
    it must stay one plain name inside them.
    """
    if not isinstance(name, str) or not name.strip():
        return "an empty or non-text scenario name"
    if len(name) > MAX_SCENARIO_NAME:
        return f"a scenario name longer than {MAX_SCENARIO_NAME} characters"
    try:
        name.encode("utf-8")
    except UnicodeEncodeError:  # a lone surrogate (JSON's "\ud800"): no file system can name it
        return f"scenario name {ascii(name)} is not valid Unicode text"
    if name.lower() in RUN_LEVEL_FILES:
        return f"scenario name {name!r} is the name of the run folder's own file"
    if name.startswith(".") or any(c in name for c in "/\\") or any(ord(c) < 32 or ord(c) == 127 for c in name):
        return (f"scenario name {name!r} is not a plain folder name (no '/', '\\', control characters, "
                "or a leading '.')")  # fmt: skip
    return None


def scenario_dirname(name: str) -> str:
    """Folder of scenario ``name`` inside a run folder; :class:`RunFolderError` for a name that is not a plain one."""
    problem = scenario_name_problem(name)
    if problem:
        raise RunFolderError(problem)
    return name.lower()


# ---------------------------------------------------------------------------------------- JSON


def _jsonable(value: Any) -> Any:
    """``value`` with numpy scalars/arrays as Python and every non-finite float as None."""
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def strict_json(data: Any) -> str:
    """``data`` as strict JSON text (``null`` for NaN and inf; never a bare ``NaN``)."""
    return json.dumps(_jsonable(data), indent=2, allow_nan=False)


MAX_JSON_BYTES = 64 << 20  # a run's JSON files are kilobytes; anything this large is not ours


def regular_file(path: Path) -> Path:
    """``path`` if it is a regular file (a pipe or a device would block a read); raises :class:`RunFolderError`."""
    if path.exists() and not path.is_file():
        raise RunFolderError(f"{path}: not a regular file")
    return path


def _read_json(path: Path, strict: bool = True) -> dict:
    """A JSON object from ``path``; ``strict``: refuse NaN and Infinity (folders older than the schema have them)."""
    try:
        regular_file(path)
        if path.exists() and path.stat().st_size > MAX_JSON_BYTES:
            raise RunFolderError(f"{path}: larger than {MAX_JSON_BYTES >> 20} MiB: not a run file")
        data = jsonfile.loads(path.read_text(), parse_constant=_no_constant if strict else None)
    except FileNotFoundError:
        raise RunFolderError(f"{path}: missing") from None
    except RecursionError:
        raise RunFolderError(f"{path}: not valid JSON (nested too deeply)") from None
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise RunFolderError(f"{path}: not valid JSON ({str(exc).splitlines()[0]})") from None
    if not isinstance(data, dict):
        raise RunFolderError(f"{path}: expected a JSON object")
    return data


def _no_constant(name: str) -> None:
    raise ValueError(f"{name} is not JSON (write null)")


# ---------------------------------------------------------------------------------------- writer


SCENARIO_FILES = ("profile.yaml", "episodes.csv", "traces.npz", "summary.json")


def write_scenario(
    folder: Path, profile: Profile, episodes: pd.DataFrame, traces: dict[str, np.ndarray], summary: dict
) -> Path:
    """Write one scenario's folder; the episodes and traces must follow the schema.

    Args:
        folder: ``RUN/<scenario>``; created if missing.
        profile: the resolved profile as the controller flew it.
        episodes: one row per episode, columns ``EPISODE_COLUMNS`` in order.
        traces: every key of ``TRACE_KEYS`` with its shape (``n`` = ``len(episodes)``).
        summary: metrics and controller; written as strict JSON.
    """
    episodes = with_optional_columns(episodes)
    if list(episodes.columns) != list(EPISODE_COLUMNS):
        raise ValueError(f"episodes columns {list(episodes.columns)} are not EPISODE_COLUMNS")
    problem = _trace_problem(traces, len(episodes))
    if problem:
        raise ValueError(f"traces: {problem}")
    folder = Path(folder)
    made = not folder.exists()
    folder.mkdir(parents=True, exist_ok=True)
    try:
        with writing(folder / "profile.yaml"):
            dump_profile(profile, folder / "profile.yaml")
        with writing(folder / "episodes.csv"):
            episodes.to_csv(folder / "episodes.csv", index=False)
        with writing(folder / "traces.npz"):
            np.savez_compressed(folder / "traces.npz", **{k: traces[k] for k in TRACE_KEYS})
        with writing(folder / "summary.json"):
            (folder / "summary.json").write_text(strict_json(summary))
    except BaseException:  # a full disk, a file-size limit, Ctrl-C: no half-written scenario stays behind
        for name in SCENARIO_FILES:
            (folder / name).unlink(missing_ok=True)
        if made:
            with contextlib.suppress(OSError):
                folder.rmdir()
        raise
    return folder


def write_run(folder: Path, meta: dict) -> Path:
    """Write ``folder/run.json`` (``RUN_FIELDS`` plus extras) as strict JSON, with the schema version."""
    missing = [k for k in RUN_FIELDS if k != "schema_version" and k not in meta]
    if missing:
        raise ValueError(f"run.json needs {', '.join(missing)}")
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "run.json"
    with writing(path):
        path.write_text(strict_json({"schema_version": SCHEMA_VERSION, **meta}))
    return path


# ---------------------------------------------------------------------------------------- reader


def _trace_problem(traces: dict[str, np.ndarray], n: int) -> str | None:
    """What is wrong with ``traces`` for ``n`` episodes, or None."""
    missing = [k for k in TRACE_KEYS if k not in traces]
    if missing:
        return f"missing arrays {', '.join(missing)}"
    t_len = traces["t_s"].shape[0] if traces["t_s"].ndim == 1 else -1
    if t_len < 0:
        return f"t_s has shape {traces['t_s'].shape}, want (T,)"
    for k in ("t_s", *VECTOR_TRACES):  # numbers; time and positions finite too: figures and replays draw them
        if traces[k].dtype.kind not in "fiu":
            return f"{k} holds {traces[k].dtype} values, want numbers"
        if k in ("t_s", "drone_pos", "pad_pos", "target") and not np.isfinite(traces[k]).all():
            return f"{k} holds NaN or infinite values"
    t_s = traces["t_s"].astype(float)
    if t_len > 1 and not (np.diff(t_s) > 0).all():  # a replay's frame times and a figure's axis need it
        return "t_s does not increase from step to step"
    if t_len and not (0 <= t_s[0] and t_s[-1] <= MAX_TRACE_S):
        return f"t_s runs outside 0-{MAX_TRACE_S:.0f} s"
    for k in VECTOR_TRACES:
        if traces[k].shape != (t_len, n, 3):
            return f"{k} has shape {traces[k].shape}, want (T, n, 3) = ({t_len}, {n}, 3)"
    if traces["active"].shape != (t_len, n) or traces["active"].dtype != bool:
        return f"active has shape {traces['active'].shape} {traces['active'].dtype}, want ({t_len}, {n}) bool"
    return None


@dataclass
class ScenarioFolder:
    """One scenario of a run: validated episodes and summary; traces read on demand."""

    name: str
    folder: Path
    episodes: pd.DataFrame
    summary: dict

    def traces(self) -> dict[str, np.ndarray]:
        """Every array of ``traces.npz``, shapes checked against the episodes."""
        path = regular_file(self.folder / "traces.npz")
        try:
            _check_npz_sizes(path)
            with np.load(path, allow_pickle=False) as data:
                out = {k: data[k] for k in data.files}
        except FileNotFoundError:
            raise RunFolderError(f"{path}: missing") from None
        except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
            raise RunFolderError(f"{path}: unreadable traces ({str(exc).splitlines()[0]})") from None
        problem = _trace_problem(out, len(self.episodes))
        if problem:
            raise RunFolderError(f"{path}: {problem}")
        return out


@dataclass
class RunFolder:
    """A run folder as read by :func:`read_run`."""

    folder: Path
    meta: dict
    scenarios: dict[str, ScenarioFolder] = field(default_factory=dict)

    @property
    def kind(self) -> str:
        return str(self.meta.get("kind", "eval"))

    @property
    def controller(self) -> str:
        return str(self.meta.get("controller") or "controller")

    @property
    def realism(self) -> str:
        """The realism flown, as text ('' when run.json predates the field)."""
        value = self.meta.get("realism")
        if isinstance(value, dict):
            return ", ".join(f"{k} {v}" for k, v in value.items())
        return "" if value is None else str(value)


def _ends_with_newline(path: Path) -> bool:
    with open(path, "rb") as f:
        f.seek(0, os.SEEK_END)
        if f.tell() == 0:
            return True
        f.seek(-1, os.SEEK_END)
        return f.read(1) == b"\n"


def with_optional_columns(episodes: pd.DataFrame) -> pd.DataFrame:
    """``episodes`` with every missing :data:`OPTIONAL_COLUMNS` column inserted in its place, empty."""
    missing = [c for c in OPTIONAL_COLUMNS if c not in episodes.columns]
    if not missing:
        return episodes
    episodes = episodes.copy()
    for c in missing:
        episodes.insert(min(list(EPISODE_COLUMNS).index(c), len(episodes.columns)), c, np.nan)
    return episodes


def _check_npz_sizes(path: Path) -> None:
    """Refuse an ``.npz`` whose arrays claim more bytes than their members hold (read before any allocation)."""
    with zipfile.ZipFile(path) as z:
        for info in z.infolist():
            with z.open(info) as f:
                version = np.lib.format.read_magic(f)
                read_header = np.lib.format.read_array_header_1_0 if version == (1, 0) else (
                    np.lib.format.read_array_header_2_0)  # fmt: skip
                shape, _, dtype = read_header(f)  # the header only
                claimed = int(np.prod(shape, dtype=np.float64)) * dtype.itemsize
                if claimed > info.file_size:
                    raise ValueError(f"{info.filename} claims {claimed} bytes in a {info.file_size}-byte member")


def numbers_problem(df: pd.DataFrame, columns: list[str]) -> str | None:
    """Why ``columns`` of a CSV read into ``df`` are not all numbers (text, true/false, infinity), or None.

    An empty cell (NaN) means "none" and passes; no measurement is infinite.
    """
    bad = [c for c in columns if not pd.api.types.is_numeric_dtype(df[c]) or pd.api.types.is_bool_dtype(df[c])]
    if bad:
        return f"non-numeric values in {', '.join(bad)}"
    infinite = [c for c in columns if np.isinf(df[c].to_numpy(float)).any()]
    return f"infinite values in {', '.join(infinite)}" if infinite else None


def read_episodes(path: Path, expected_rows: int | None = None) -> pd.DataFrame:
    """Read and check one ``episodes.csv`` (columns, outcomes, numeric columns, row count)."""
    regular_file(path)
    try:
        df = pd.read_csv(path, keep_default_na=True)
    except FileNotFoundError:
        raise RunFolderError(f"{path}: missing") from None
    except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise RunFolderError(f"{path}: not a readable CSV ({str(exc).splitlines()[0]})") from None
    if len(df) and not _ends_with_newline(path):  # the writer ends every row with one; a cut row reads as NaN
        raise RunFolderError(f"{path}: truncated (the last row has no line end)")
    df = with_optional_columns(df)
    missing = [c for c in EPISODE_COLUMNS if c not in df.columns]
    if missing:
        raise RunFolderError(f"{path}: missing columns {', '.join(missing)}")
    with path.open(encoding="utf-8", errors="replace", newline="") as f:
        rows = csv.reader(f)
        header = next(rows, [])
        twice = sorted({c for c in header if header.count(c) > 1})
        if twice:  # pandas would rename the second and read the first
            raise RunFolderError(f"{path}: column {', '.join(twice)} appears twice in the header")
        for k, row in enumerate(rows, start=1):
            if len(row) != len(header):  # pandas would fill a short row's missing cells with "none"
                raise RunFolderError(f"{path}: row {k} has {len(row)} cells, the header {len(header)}")
    if df.empty:  # a header and no rows: not "non-numeric values", which is what the checks below would say
        raise RunFolderError(f"{path}: no episodes (a header and no rows)")
    problem = numbers_problem(df, [c for c in EPISODE_COLUMNS if c not in TEXT_COLUMNS])
    if problem:
        raise RunFolderError(f"{path}: {problem}")
    for c, (lo, hi) in VALUE_RANGES.items():
        v = df[c].to_numpy(float)
        tol = 1e-6 * max(1.0, abs(lo), abs(hi))  # a correlation computed as 1.0000000002 is still 1
        outside = np.flatnonzero((v < lo - tol) | (v > hi + tol))  # NaN (none) compares False
        if outside.size:
            row = int(outside[0])
            raise RunFolderError(f"{path}: {c} reads {v[row]:.6g} in row {row + 1}, outside {lo:g} to {hi:g}")
    if not set(df["outcome"].dropna()) <= set(OUTCOMES):
        raise RunFolderError(f"{path}: outcome must be success, crash or timeout")
    if expected_rows is not None and len(df) != expected_rows:
        raise RunFolderError(f"{path}: {len(df)} episodes, run.json says {expected_rows}")
    return df


def _episode_counts(meta: dict, names: list[str], path: Path) -> dict[str, int | None]:
    """Episodes per scenario from run.json; folders older than the schema may give one int or none."""
    episodes = meta.get("episodes")
    if isinstance(episodes, dict):
        counts = {n: episodes.get(n) for n in names}
    elif "schema_version" not in meta:
        counts = dict.fromkeys(names, episodes if isinstance(episodes, int) else None)
    else:
        raise RunFolderError(f"{path}: 'episodes' must map each scenario to its episode count")
    if "schema_version" in meta and not all(isinstance(v, int) and not isinstance(v, bool) for v in counts.values()):
        raise RunFolderError(f"{path}: 'episodes' lacks a count for some scenario")
    return counts


def read_run(folder: Path) -> RunFolder:
    """Read and validate an eval, baseline or fly run folder; raise :class:`RunFolderError`."""
    folder = Path(folder)
    path = folder / "run.json"
    meta = _read_json(path)
    version = meta.get("schema_version", SCHEMA_VERSION)
    if version != SCHEMA_VERSION:
        raise RunFolderError(f"{path}: schema_version {version!r}, this version reads {SCHEMA_VERSION}")
    names = meta.get("scenarios")
    if meta.get("command") == "calibrate":  # a calibration folder holds no episodes to report
        raise RunFolderError(f"{folder}: a calibrate folder (its tables are comparison.md and comparison.csv); "
                             "report reads eval, baseline and fly runs")  # fmt: skip
    if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
        raise RunFolderError(f"{path}: no 'scenarios' list")
    for name in names:
        problem = scenario_name_problem(name)
        if problem:
            raise RunFolderError(f"{path}: {problem}")
    if len({scenario_dirname(n) for n in names}) != len(names):
        raise RunFolderError(f"{path}: two scenarios share a folder name")
    changes = meta.get("guidance_changes")
    if changes is not None and not (isinstance(changes, dict) and all(isinstance(k, str) for k in changes)):
        raise RunFolderError(f"{path}: 'guidance_changes' must map guidance fields to their values")
    if not isinstance(meta.get("zero_residual", False), bool):
        raise RunFolderError(f"{path}: 'zero_residual' must be true or false")
    counts = _episode_counts(meta, names, path)
    run = RunFolder(folder, meta)
    for name in names:
        sub = folder / scenario_dirname(name)
        episodes = read_episodes(sub / "episodes.csv", counts[name])
        summary = _read_json(sub / "summary.json", strict="schema_version" in meta)
        run.scenarios[name] = ScenarioFolder(name, sub, episodes, summary)
    return run
