"""The run-folder schema: one writer, one validating reader, strict JSON."""

import json
import math

import numpy as np
import pandas as pd
import pytest

from tornadodrone import runfolder
from tornadodrone.errors import BadInputError
from tornadodrone.profiles import Profile
from tornadodrone.runfolder import EPISODE_COLUMNS, RunFolderError, read_run, strict_json, write_run, write_scenario

N, T = 3, 5


def episodes(n=N) -> pd.DataFrame:
    rows = [{c: 0.0 for c in EPISODE_COLUMNS} | {"episode": i, "seed": 7 + i, "outcome": "success", "crash": ""}
            for i in range(n)]  # fmt: skip
    rows[0]["touchdown_offset_cm"] = math.nan  # an empty cell is a number too
    return pd.DataFrame(rows, columns=list(EPISODE_COLUMNS))


def traces(n=N, t=T) -> dict:
    out = {k: np.zeros((t, n, 3), np.float32) for k in runfolder.VECTOR_TRACES}
    return out | {"active": np.ones((t, n), bool), "t_s": np.arange(t) / 30}


def write(folder, n=N):
    write_scenario(folder / "spl", Profile(name="SPL"), episodes(n), traces(n),
                   {"episodes": n, "velocity_correlation": {"mean": math.nan}})  # fmt: skip
    write_run(folder, {"kind": "eval", "controller": "agent", "controller_config": {"action_scale_m": 0.25},
                       "realism": "calibrated", "scenarios": ["SPL"], "episodes": {"SPL": n}, "seed": 1})  # fmt: skip
    return folder


def test_written_folder_reads_back(tmp_path):
    run = read_run(write(tmp_path))
    assert run.kind == "eval" and run.controller == "agent" and run.meta["schema_version"] == runfolder.SCHEMA_VERSION
    assert run.realism == "calibrated"
    sc = run.scenarios["SPL"]
    assert len(sc.episodes) == N and sc.traces()["drone_pos"].shape == (T, N, 3)
    assert sc.summary["velocity_correlation"]["mean"] is None


def test_json_is_strict():
    text = strict_json({"a": math.nan, "b": [np.float64(math.inf), np.float32(1.5)], "c": np.int64(3)})
    assert json.loads(text, parse_constant=lambda c: pytest.fail(c)) == {"a": None, "b": [None, 1.5], "c": 3}


def test_real_run_summary_is_strict_json(tmp_path):
    from tornadodrone.ekf import EkfPidBaseline
    from tornadodrone.evaluation.runner import run_scenario
    from tornadodrone.profiles import load_profile, resolve_scenarios

    prof = load_profile(resolve_scenarios("spl")[0])  # static pad: velocity correlation is NaN
    run_scenario(prof, lambda n, dt: EkfPidBaseline(n, dt, prof.baseline), episodes=2, seed=0, out_dir=tmp_path)
    text = (tmp_path / "summary.json").read_text()
    assert "NaN" not in text and json.loads(text)["velocity_correlation"]["mean"] is None


def _rewrite_csv(path, change):
    change(pd.read_csv(path)).to_csv(path, index=False)


@pytest.mark.parametrize(
    "damage, named, says",
    [
        (lambda d: _rewrite_csv(d / "spl/episodes.csv", lambda df: df.drop(index=2)),
         "spl/episodes.csv", "2 episodes, run.json says 3"),
        (lambda d: _rewrite_csv(d / "spl/episodes.csv", lambda df: df.assign(wind_fraction="lots")),
         "spl/episodes.csv", "wind_fraction"),
        (lambda d: _rewrite_csv(d / "spl/episodes.csv", lambda df: df.assign(touchdown_offset_cm=float("inf"))),
         "spl/episodes.csv", "infinite values in touchdown_offset_cm"),
        (lambda d: _rewrite_csv(d / "spl/episodes.csv", lambda df: df.assign(outcome="landed")),
         "spl/episodes.csv", "outcome"),
        (lambda d: (d / "spl/summary.json").write_text('{"mean": NaN}'), "spl/summary.json", "NaN"),
        (lambda d: (d / "run.json").write_text(json.dumps({**json.loads((d / "run.json").read_text()),
                                                           "schema_version": 99})), "run.json", "99"),
        (lambda d: (d / "run.json").write_text(json.dumps({**json.loads((d / "run.json").read_text()),
                                                           "episodes": 3})), "run.json", "episodes"),
    ],
)  # fmt: skip
def test_bad_folder_is_one_line_naming_the_file(tmp_path, damage, named, says):
    folder = write(tmp_path)
    damage(folder)
    with pytest.raises(RunFolderError) as exc:
        read_run(folder)
    msg = str(exc.value)
    assert isinstance(exc.value, BadInputError) and "\n" not in msg and named in msg and says in msg


def test_trace_shapes_are_checked(tmp_path):
    folder = write(tmp_path)
    bad = traces() | {"target": np.zeros((T, N + 1, 3), np.float32)}
    np.savez_compressed(folder / "spl/traces.npz", **bad)
    with pytest.raises(RunFolderError, match=r"spl/traces.npz: target has shape \(5, 4, 3\)"):
        read_run(folder).scenarios["SPL"].traces()


def test_writer_refuses_what_the_schema_does_not_say(tmp_path):
    with pytest.raises(ValueError, match="EPISODE_COLUMNS"):
        write_scenario(tmp_path, Profile(), episodes().drop(columns=["crash"]), traces(), {})
    with pytest.raises(ValueError, match="active"):
        write_scenario(tmp_path, Profile(), episodes(), traces() | {"active": np.ones((T, N), int)}, {})
    with pytest.raises(ValueError, match="seed"):
        write_run(tmp_path, {"kind": "eval", "controller": "x", "controller_config": {}, "scenarios": [],
                             "episodes": {}})  # fmt: skip
