"""Property-based (hypothesis): each class of hostile input, drawn at random, is refused in one line.

One property per class of `tests/test_hostile.py`'s cases, in process (no command started per
example): names from files stay names inside their folder; JSON of any shape or depth is a run
or a RunFolderError; an npz header cannot make us allocate what its member does not hold; a trial
record or a checkpoint state of any shape is read or refused; ``--force`` removes only what a
manifest lists; and an error line stays one printable line whatever the path holds.
"""

from __future__ import annotations

import io
import json
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from tornadodrone.cli import _printable
from tornadodrone.ekf import EkfPidBaseline
from tornadodrone.errors import BadInputError
from tornadodrone.evaluation.suite import run_suite
from tornadodrone.jsonfile import MAX_JSON_DEPTH
from tornadodrone.outdir import MANIFEST, prepare_output_folder, release_folders
from tornadodrone.policy.checkpoint import CheckpointError, _read_file, _read_state
from tornadodrone.profiles import load_profile, parse_profile, resolve_scenarios
from tornadodrone.runfolder import RunFolderError, read_run, scenario_dirname, scenario_name_problem
from tornadodrone.sweep.results import SweepError, read_trial_record

# No deadline (CI shares its machine); no example database written into the tree.
PROPS = settings(max_examples=120, deadline=None, database=None,
                 suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])  # fmt: skip

# Text that reaches for paths and terminals: separators, dots, control and escape characters.
NASTY = st.text(st.sampled_from(list("./\\~ \t\n\r\x00\x1b[0m:;*?'\"aZ9é\u2028\u202e")) | st.characters(), max_size=40)
JSON_VALUES = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False) | NASTY,
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(NASTY, inner, max_size=4),
    max_leaves=20,
)


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory) -> Path:
    """A real two-episode baseline run of SPL, 2 s long: the template each example damages a copy of."""
    data = load_profile(resolve_scenarios("spl")[0]).model_dump(mode="json")
    data["env"]["episode_s"] = 2.0
    prof = parse_profile(data, "spl")
    out = tmp_path_factory.mktemp("run") / "run"
    run_suite([prof], lambda p: (lambda n, dt: EkfPidBaseline(n, dt, p.baseline)), "baseline", out, 2, 1)
    release_folders()
    return out


def _copy(run_folder: Path, tmp: Path) -> Path:
    dst = tmp / "run"
    if dst.exists():
        shutil.rmtree(dst)
    shutil.copytree(run_folder, dst)
    return dst


# ------------------------------------------------------------------------ names are not paths


@PROPS
@given(NASTY)
@example("\ud800")  # a lone surrogate, as JSON's "\ud800" reads: it passed the name check once
def test_a_scenario_name_is_refused_or_stays_one_folder_inside_the_run(tmp_path, name):
    if scenario_name_problem(name) is not None:
        with pytest.raises(RunFolderError):
            scenario_dirname(name)
        return
    inside = (tmp_path / scenario_dirname(name)).resolve()
    assert inside.parent == tmp_path.resolve()


@PROPS
@given(st.lists(NASTY, min_size=1, max_size=3))
def test_scenario_names_in_run_json_never_lead_outside_the_run(tmp_path_factory, run_folder, names):
    run = _copy(run_folder, tmp_path_factory.mktemp("names"))
    meta = json.loads((run / "run.json").read_text())
    meta["scenarios"] = names
    meta["episodes"] = {n: 2 for n in names}
    (run / "run.json").write_text(json.dumps(meta))
    try:
        read = read_run(run)
    except RunFolderError as exc:
        assert "\n" not in _printable(str(exc))
        return
    for sc in read.scenarios.values():  # only names that are plain folders of this run get this far
        assert sc.folder.resolve().parent == run.resolve()


# ------------------------------------------------------------------------ JSON of any shape or depth


@PROPS
@given(JSON_VALUES, st.sampled_from(["run.json", "spl/summary.json"]))
def test_any_json_in_a_run_file_is_a_run_or_one_run_folder_error(tmp_path_factory, run_folder, value, where):
    run = _copy(run_folder, tmp_path_factory.mktemp("json"))
    (run / where).write_text(json.dumps(value))
    try:
        read_run(run)
    except RunFolderError:
        pass


@PROPS
@given(st.integers(1, 200_000), st.sampled_from(["[", '{"a":']), st.sampled_from(["run.json", "spl/summary.json"]))
def test_json_nested_to_any_depth_is_a_run_or_one_run_folder_error(tmp_path_factory, run_folder, depth, opener, where):
    run = _copy(run_folder, tmp_path_factory.mktemp("deep"))
    closer = "]" if opener == "[" else "}"
    (run / where).write_text(opener * depth + "1" + closer * depth)
    try:
        read_run(run)
    except RunFolderError:
        return
    assert depth <= MAX_JSON_DEPTH  # deeper is not a file of ours: refused, at any depth, in one line


@PROPS
@given(st.binary(max_size=400), st.sampled_from(["run.json", "spl/summary.json", "spl/episodes.csv"]))
def test_random_bytes_in_a_run_file_are_one_run_folder_error(tmp_path_factory, run_folder, blob, where):
    run = _copy(run_folder, tmp_path_factory.mktemp("bytes"))
    (run / where).write_bytes(blob)
    with pytest.raises(RunFolderError):
        read_run(run)


# ------------------------------------------------------------------------ bounded reads


def _npz_with_header(shape: tuple[int, ...], dtype: str, payload: bytes) -> bytes:
    member = io.BytesIO()
    np.lib.format.write_array_header_1_0(member, {"descr": dtype, "fortran_order": False, "shape": shape})
    member.write(payload)
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w") as z:
        z.writestr("drone_pos.npy", member.getvalue())
    return out.getvalue()


@PROPS
@given(st.lists(st.integers(0, 2**31), min_size=1, max_size=4).map(tuple), st.sampled_from(["<f4", "<f8", "|b1"]),
       st.binary(max_size=64))  # fmt: skip
def test_an_npz_header_cannot_ask_for_more_than_its_member_holds(tmp_path_factory, run_folder, shape, dtype, payload):
    run = _copy(run_folder, tmp_path_factory.mktemp("npz"))
    (run / "spl" / "traces.npz").write_bytes(_npz_with_header(shape, dtype, payload))
    with pytest.raises(RunFolderError):  # refused before numpy allocates; never a MemoryError
        read_run(run).scenarios["SPL"].traces()


# ------------------------------------------------------------------------ sweep trials, checkpoints


@PROPS
@given(JSON_VALUES)
def test_any_trial_json_is_a_trial_record_or_one_sweep_error(tmp_path_factory, value):
    folder = tmp_path_factory.mktemp("trial") / "trial_0"
    folder.mkdir()
    (folder / "trial.json").write_text(json.dumps(value))
    try:
        record = read_trial_record(folder)
    except SweepError:
        return
    assert record["trial_id"] == "trial_0" and isinstance(record["params"], dict)


STATE_KEYS = ["num_timesteps", "n_updates", "last_eval_step", "best_eval_step", "wall_s", "best_eval_success",
              "best_eval_offset_cm", "last_eval_success"]  # fmt: skip


@PROPS
@given(st.dictionaries(st.sampled_from(STATE_KEYS) | NASTY, JSON_VALUES, max_size=8))
def test_any_checkpoint_state_is_read_with_its_types_or_one_checkpoint_error(tmp_path_factory, state):
    path = tmp_path_factory.mktemp("ckpt") / "state.json"
    path.write_text(json.dumps(state))
    try:
        read = _read_file(path, _read_state)
    except CheckpointError as exc:
        assert str(path) in str(exc)
        return
    for key in ("num_timesteps", "n_updates"):
        assert isinstance(read[key], int) and not isinstance(read[key], bool) and read[key] >= 0


# ------------------------------------------------------------------------ --force keeps user files

ENTRY = st.text(st.sampled_from(list("abcXY_-.")), min_size=1, max_size=6).filter(lambda n: n not in (".", ".."))


@PROPS
@given(st.sets(ENTRY, min_size=1, max_size=6), st.sets(ENTRY, max_size=4), st.sets(ENTRY, min_size=1, max_size=3))
def test_force_removes_only_what_the_manifest_recorded(tmp_path_factory, user, recorded, owned):
    folder = tmp_path_factory.mktemp("out") / "out"
    folder.mkdir()
    for name in user:
        (folder / name).write_text(f"the user's own {name}")
    mine = recorded - user  # what an earlier command wrote and recorded
    for name in mine:
        (folder / name).mkdir()
        (folder / name / "episodes.csv").write_text("old")
    (folder / MANIFEST).write_text(json.dumps({"entries": sorted(recorded)}))
    try:
        prepare_output_folder(folder, force=True, owned=sorted(owned))
        refused = False
    except BadInputError as exc:
        refused = True
        assert len(str(exc).splitlines()) == 1
    finally:
        release_folders()
    for name in user - recorded:  # never recorded by us: untouched, refused or not
        assert (folder / name).read_text() == f"the user's own {name}"
    if refused:  # refused before anything was removed
        assert all((folder / n).exists() for n in mine)
    else:
        assert not any((folder / n).exists() for n in mine)
        assert not (owned & (user - recorded))  # it would have overwritten a user file: refused above


# ------------------------------------------------------------------------ one printable line


@PROPS
@given(st.text(max_size=200))
def test_an_error_line_is_one_printable_line_whatever_it_names(text):
    line = _printable(f"error: {text}: missing")
    assert line.isprintable() and len(line.splitlines()) == 1
