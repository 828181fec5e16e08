"""Bad input: every case is one line on stderr, exit 2, no traceback, nothing written."""

from __future__ import annotations

import json
import os
import resource
from pathlib import Path

import numpy as np
import pytest
import yaml
from safetensors.numpy import save_file
from typer.testing import CliRunner

from tornadodrone import outdir
from tornadodrone.cli import app
from tornadodrone.errors import BadInputError
from tornadodrone.policy import BUNDLED_POLICY, MlpActor, PolicyError
from tornadodrone.policy.actor import FORMAT, random_actor
from tornadodrone.policy.agent import Agent, training_meta
from tornadodrone.profiles import (
    Profile,
    ProfileError,
    dump_profile,
    load_profile,
    parse_profile,
    parse_yaml_text,
    read_yaml_file,
)

# What an exported actor always carries (dimensions are the random actor's own).
TRAINED_META = {k: v for k, v in training_meta(Profile()).items() if k not in ("obs_dim", "act_dim")}

ROOT = Path(__file__).resolve().parents[1]
# Sweep profiles are another schema (tests/test_sweep.py checks them); realisms are env.realism fields.
SHIPPED = sorted(p for p in (ROOT / "profiles").rglob("*.yaml") if p.parent.name not in ("sweep", "realism"))
REALISMS = sorted((ROOT / "profiles" / "realism").glob("*.yaml"))


def error_line(result) -> str:
    """The one line a refused command prints on stderr (asserting exit 2 and no traceback)."""
    lines = [ln for ln in result.stderr.splitlines() if ln.strip()]
    assert result.exit_code == 2, (result.exit_code, result.output)
    assert len(lines) == 1 and "Traceback" not in result.output, result.output
    return lines[0]


def invoke(*args: str):
    return CliRunner().invoke(app, [str(a) for a in args])


# --- profiles ---------------------------------------------------------------------------------


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_shipped_profile_passes_the_stricter_checks(path):
    load_profile(path)


@pytest.mark.parametrize("path", REALISMS, ids=lambda p: p.name)
def test_every_shipped_realism_is_a_realism(path):
    fields = read_yaml_file(path, "realism")
    assert parse_profile({"env": {"realism": fields}}).env.realism.name == path.stem


BAD_PROFILES = {
    "top_level_typo": ("name: x\ntrian:\n  steps: 5\n", "trian"),
    "nested_typo": ("env:\n  pad:\n    sise_m: 1\n", "env.pad.sise_m"),
    "physics_hz_absurd": ("env:\n  physics_hz: 2.4e+24\n", "env.physics_hz"),
    "physics_hz_huge_int": ("env:\n  physics_hz: 2400000000000000000000000\n", "env.physics_hz"),
    "physics_hz_bool": ("env:\n  physics_hz: true\n", "env.physics_hz"),
    "episode_inf": ("env:\n  episode_s: .inf\n", "env.episode_s"),
    "episode_nan": ("env:\n  episode_s: .nan\n", "env.episode_s"),
    "episode_day": ("env:\n  episode_s: 86400\n", "env.episode_s"),
    "observation_zero": ("env:\n  observation:\n    angle_rad: 0\n", "env.observation.angle_rad"),
    "observation_negative": ("env:\n  observation:\n    velocity_xy_mps: -3\n", "env.observation.velocity_xy_mps"),
    "seed_negative": ("seed: -1\n", "seed"),
    "seed_too_big": ("seed: 4294967296\n", "seed"),
    "eval_seed_negative": ("evaluation:\n  seed: -2\n", "evaluation.seed"),
    "emulator_seed_negative": (
        "flight:\n  emulator:\n    seed: -1\n", "flight.emulator.seed"),  # fmt: skip
    "policy_hz_zero": ("env:\n  policy_hz: 0\n", "env.policy_hz"),
    "policy_above_physics": ("env:\n  physics_hz: 20\n  policy_hz: 30\n", "at most physics_hz"),
    "cf_pid_slow_physics": ("env:\n  controller: crazyflie-pid\n  physics_hz: 1200\n", "multiple of 500"),
    "action_scale_big": ("env:\n  action_scale_m: 1.0e9\n", "env.action_scale_m"),
    "arena_zero": ("env:\n  arena_m: [3, 0, 3]\n", "arena_m"),
    "start_range_inverted": ("env:\n  start:\n    radius_m: [1.0, 0.2]\n", "radius_m"),
    "rpm_range_inverted": ("env:\n  wind:\n    impeller:\n      rpm_range: [9000, 3000]\n", "rpm_range"),
    "episodes_zero": ("evaluation:\n  episodes: 0\n", "evaluation.episodes"),
    "train_steps_negative": ("train:\n  steps: -5\n", "train.steps"),
    "eval_scenarios_empty": ("train:\n  eval_scenarios: []\n", "train.eval_scenarios"),
    "name_with_slash": ("name: ../../etc\n", "name"),
    "name_with_newline": ('name: "a\\nb"\n', "name"),
    "fence_inverted": (
        "flight:\n  emulator: {}\n  arena_min_m: [2.5, -2.5, -0.1]\n  arena_max_m: [-2.5, 2.5, 2.5]\n", "arena_min_m"),
    "ceiling_below_takeoff": ("flight:\n  emulator: {}\n  arena_max_m: [2.5, 2.5, 1.0]\n", "start_height_m"),
    "billion_laughs": (
        "x: &a [lol, lol, lol, lol, lol, lol, lol, lol, lol]\n"
        + "".join(f"x{i}: &a{i} [{', '.join(['*a' if i == 0 else f'*a{i - 1}'] * 9)}]\n" for i in range(9)),
        "aliases",
    ),
    "one_alias": ("env: &e {}\nbaseline: *e\n", "aliases"),
    "python_tag": ('x: !!python/object/apply:os.system ["echo pwned"]\n', "python/object"),
    "deep_flow": ("x: " + "[" * 50_000 + "]" * 50_000 + "\n", "nest"),
    "deep_block": ("x:\n" + "".join("  " * i + "a:\n" for i in range(1, 100)), "nested deeper"),
    "not_a_mapping": ("- 1\n- 2\n", "expected a mapping"),
    "bad_yaml": ("env: [1, 2\n", "not valid YAML at line"),
    "duplicate_top_key": ("seed: 1\nname: a\nseed: 2\n", "line 3: duplicate key 'seed'"),
    "duplicate_nested_key": ("env:\n  pad: {size_m: 0.3, motions: [static], size_m: 0.4}\n", "duplicate key 'size_m'"),
    "set_for_a_tuple": ("env: {arena_m: !!set {1, 2, 3}}\n", "YAML sets (!!set) are not allowed"),
}


@pytest.mark.parametrize("sweep", ["sweep/seeds", "sweep/search", "sweep/agent"])
def test_check_validates_a_shipped_sweep_profile_and_its_base(sweep):
    res = invoke("check", sweep)
    assert res.exit_code == 0 and "ok — sweep" in res.stdout and "base 'tornado'" in res.stdout, res.output


def test_check_names_a_sweep_profiles_bad_field(tmp_path):
    (tmp_path / "s.yaml").write_text("name: s\nbase: tornado\nseedz: [1]\n")
    assert "seedz" in error_line(invoke("check", tmp_path / "s.yaml"))
    (tmp_path / "b.yaml").write_text("name: s\nbase: nope\n")
    assert "nope: no such train profile" in error_line(invoke("check", tmp_path / "b.yaml"))


def test_the_same_key_in_sibling_mappings_and_in_lists_is_no_duplicate():
    text = "env:\n  pad: {size_m: 0.3, motions: [static, static]}\n  wind: {size_m: 1}\nevaluation: {seed: 1}\nseed: 2"
    assert parse_yaml_text(text)["seed"] == 2 and parse_yaml_text("- {a: 1}\n- {a: 2}\n") == [{"a": 1}, {"a": 2}]


@pytest.mark.parametrize("case", sorted(BAD_PROFILES))
def test_check_refuses_bad_profile_with_one_line_naming_file_and_field(tmp_path, case):
    text, needle = BAD_PROFILES[case]
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    line = error_line(invoke("check", path))
    assert str(path) in line and needle in line, line


def test_billion_laughs_is_refused_before_it_expands(tmp_path):
    """Refused at the first alias: memory stays put (ru_maxrss grows < 50 MB) however deep the bomb."""
    text, _ = BAD_PROFILES["billion_laughs"]
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    with pytest.raises(ProfileError, match="aliases"):
        (tmp_path / "b.yaml").write_text(text)
        load_profile(tmp_path / "b.yaml")
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before < 50_000  # kB


def test_non_utf8_profile_is_one_line(tmp_path):
    path = tmp_path / "latin1.yaml"
    path.write_bytes("name: caf\xe9\n".encode("latin-1"))
    assert "not UTF-8" in error_line(invoke("check", path))


def test_oversized_profile_is_one_line(tmp_path):
    path = tmp_path / "huge.yaml"
    path.write_text("# " + "x" * (2 << 20) + "\n")
    assert "larger than" in error_line(invoke("check", path))


def test_profile_that_is_a_folder_is_one_line(tmp_path):
    assert str(tmp_path) in error_line(invoke("check", tmp_path))


def test_control_characters_in_keys_stay_on_one_line(tmp_path):
    path = tmp_path / "k.yaml"
    path.write_text('"tri\\nan": 1\n')
    assert "unknown field" in error_line(invoke("check", path))


def test_check_resolved_to_unwritable_path_is_one_line(tmp_path):
    (tmp_path / "afile").write_text("")
    line = error_line(invoke("check", ROOT / "profiles" / "default.yaml", "--resolved", tmp_path / "afile" / "r.yaml"))
    assert "afile/r.yaml" in line
    with pytest.raises(BadInputError):
        dump_profile(parse_profile({}), tmp_path / "afile" / "r.yaml")


# --- options ------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "args, option",
    [
        (["eval", "--episodes", "0"], "--episodes"),
        (["eval", "--episodes", "-4"], "--episodes"),
        (["eval", "--seed", "-1"], "--seed"),
        (["baseline", "--episodes", "0"], "--episodes"),
        (["baseline", "--episodes", "100001"], "--episodes"),
        (["baseline", "--seed", "-7"], "--seed"),
        (["train", "--steps", "0"], "--steps"),
        (["train", "--steps", "-5"], "--steps"),
        (["train", "--seed", "-1"], "--seed"),
    ],
)
def test_zero_and_negative_counts_are_refused_before_anything_runs(tmp_path, args, option):
    out = tmp_path / "out"
    line = error_line(invoke(*args, "--out", out))
    assert option in line
    assert not out.exists()  # refused before any folder was made


# --- output folders -----------------------------------------------------------------------------


def test_out_that_is_a_file_is_one_line(tmp_path):
    target = tmp_path / "afile"
    target.write_text("keep me")
    assert "not a folder" in error_line(invoke("baseline", "--scenario", "spl", "--episodes", "1", "--out", target))
    assert target.read_text() == "keep me"
    line = error_line(invoke("baseline", "--scenario", "spl", "--episodes", "1", "--out", target / "sub"))
    assert str(target / "sub") in line


def test_out_name_too_long_is_one_line(tmp_path):
    out = tmp_path / ("x" * 300)
    assert "too long" in error_line(invoke("baseline", "--scenario", "spl", "--episodes", "1", "--out", out))


def test_read_only_out_is_one_line(tmp_path, monkeypatch):
    def refuse(*_a, **_k):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(outdir.tempfile, "mkstemp", refuse)
    line = error_line(invoke("baseline", "--scenario", "spl", "--episodes", "1", "--out", tmp_path / "ro"))
    assert "cannot write there" in line and "ro" in line


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into a mode-555 folder")
def test_read_only_out_folder_on_disk_is_one_line(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        assert str(ro) in error_line(invoke("report", ro / "x", "--out", ro / "rep"))
    finally:
        ro.chmod(0o755)


def test_report_out_onto_a_file_is_one_line(tmp_path):
    (tmp_path / "afile").write_text("")
    (tmp_path / "runs").mkdir()
    assert "not a folder" in error_line(invoke("report", tmp_path / "runs", "--out", tmp_path / "afile"))


def test_existing_run_folder_needs_force_and_force_removes_stale_scenarios(tmp_path):
    out = tmp_path / "bl"
    assert invoke("baseline", "--scenario", "spl", "--episodes", "1", "--out", out).exit_code == 0
    (out / "notes.txt").write_text("mine")
    line = error_line(invoke("baseline", "--scenario", "lmpl", "--episodes", "1", "--out", out))
    assert "--force" in line and (out / "spl" / "episodes.csv").exists()
    res = invoke("baseline", "--scenario", "lmpl", "--episodes", "1", "--out", out, "--force")
    assert res.exit_code == 0, res.output
    assert not (out / "spl").exists() and (out / "lmpl" / "episodes.csv").exists()
    assert json.loads((out / "run.json").read_text())["scenarios"] == ["LMPL"]
    assert (out / "notes.txt").read_text() == "mine"  # only what a run writes is removed


def test_eval_out_onto_an_existing_run_is_refused(tmp_path):
    out = tmp_path / "ev"
    out.mkdir()
    (out / "run.json").write_text("{}")
    assert "--force" in error_line(invoke("eval", "--scenario", "spl", "--episodes", "1", "--out", out))


def test_report_out_onto_an_existing_report_needs_force(tmp_path):
    rep = tmp_path / "rep"
    rep.mkdir()
    (rep / "report.md").write_text("old")
    assert "--force" in error_line(invoke("report", tmp_path / "none", "--out", rep))
    assert (rep / "report.md").read_text() == "old"


def test_force_clears_only_what_an_earlier_report_recorded(tmp_path):
    rep = tmp_path / "rep"
    outdir.prepare_output_folder(rep, owned=["report.md", "figures"])  # a first report records its names
    (rep / "figures").mkdir()
    (rep / "report.md").write_text("old")
    (rep / "keep.txt").write_text("mine")
    outdir.prepare_output_folder(rep, force=True, owned=["report.md", "figures"])
    assert {p.name for p in rep.iterdir()} - {outdir.LOCK} == {outdir.MANIFEST, "keep.txt"}


def test_oserror_anywhere_in_a_command_is_one_line_naming_the_path(tmp_path, monkeypatch):
    import tornadodrone.cli as cli

    def broken(*_a, **_k):
        raise OSError(13, "Permission denied", str(tmp_path / "deep" / "file"))

    monkeypatch.setattr(cli, "read_yaml_file", broken)
    line = error_line(invoke("check", ROOT / "profiles" / "default.yaml"))
    assert "Permission denied" in line and "deep/file" in line


def test_a_full_disk_is_one_line_naming_the_file_with_the_output_exit_code(tmp_path, monkeypatch):
    import tornadodrone.cli as cli

    def full(*_a, **_k):
        raise OSError(28, "No space left on device", str(tmp_path / "deep" / "file"))

    monkeypatch.setattr(cli, "read_yaml_file", full)
    res = invoke("check", ROOT / "profiles" / "default.yaml")
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert res.exit_code == 74 and len(lines) == 1 and "deep/file: No space left" in lines[0]


@pytest.mark.parametrize("how", ["dev-full", "closed-pipe"])
def test_stdout_that_takes_no_output_is_one_line_exit_74(tmp_path, how):
    import subprocess
    import sys

    cmd = [sys.executable, "-m", "tornadodrone.cli", "check", "scenarios/spl"]
    if how == "dev-full":
        with open("/dev/full", "w") as full:
            res = subprocess.run(cmd, stdout=full, stderr=subprocess.PIPE, text=True, timeout=300, check=False)
        err = res.stderr
    else:
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        proc.stdout.close()  # the reader leaves before the first line, as `| head -0` does
        err = proc.stderr.read()
        res = proc
        proc.wait(timeout=300)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert res.returncode == 74 and len(lines) == 1 and lines[0].startswith("error: stdout: "), err[-2000:]


# --- policy files -------------------------------------------------------------------------------


def _actor_file(tmp_path: Path, meta: dict | None = None, tensors: dict | None = None, name="a.safetensors") -> Path:
    base = random_actor(hidden=(8,), seed=1, meta=TRAINED_META)
    t = {}
    for k, (wt, b) in enumerate(base.weights):
        t[f"layer{k}.weight"], t[f"layer{k}.bias"] = np.ascontiguousarray(wt.T), b
    full = {**base.meta, "format": FORMAT, **(meta or {})}
    full = {k: v for k, v in full.items() if v is not None}
    path = tmp_path / name
    save_file({**t, **(tensors or {})}, str(path), metadata=full)
    return path


BAD_POLICIES = {
    "policy_hz_zero": ({"policy_hz": "0"}, None, "policy_hz"),
    "policy_hz_negative": ({"policy_hz": "-30"}, None, "policy_hz"),
    "policy_hz_float": ({"policy_hz": "30.5"}, None, "policy_hz"),
    "policy_hz_text": ({"policy_hz": "fast"}, None, "policy_hz"),
    "policy_hz_missing": ({"policy_hz": None}, None, "policy_hz"),
    "scale_nan": ({"action_scale_m": "nan"}, None, "action_scale_m"),
    "scale_inf": ({"action_scale_m": "inf"}, None, "action_scale_m"),
    "scale_zero": ({"action_scale_m": "0"}, None, "action_scale_m"),
    "scale_huge": ({"action_scale_m": "1e9"}, None, "action_scale_m"),
    "scale_negative": ({"action_scale_m": "-0.1"}, None, "action_scale_m"),
    "scale_missing": ({"action_scale_m": None}, None, "action_scale_m"),
    "obs_dim_wrong": ({"obs_dim": "14"}, None, "observations"),
    "obs_dim_text": ({"obs_dim": "fifteen"}, None, "obs_dim"),
    "format_wrong": ({"format": "other/1"}, None, "format"),
    "card_not_json": ({"card": "{oops"}, None, "card"),
    "card_not_object": ({"card": "[1, 2]"}, None, "card"),
    "control_chars": ({"policy_hz": "3\n0"}, None, "policy_hz"),
    "long_string": ({"obs_dim": "1" * 100}, None, "obs_dim"),
    "profile_bad_yaml": ({"profile": "env: [1, 2\n"}, None, "embedded profile"),
    "profile_bad_field": ({"profile": "env:\n  policy_hz: 0\n"}, None, "embedded profile"),
    "profile_alias_bomb": ({"profile": "a: &a [1]\nb: *a\n"}, None, "embedded profile"),
    "weights_nan": (None, {"layer0.bias": np.full(8, np.nan, np.float32)}, "NaN"),
    "weights_int": (None, {"layer0.bias": np.zeros(8, np.int32)}, "not float"),
    "weights_huge": (None, {"layer0.weight": np.full((8, 15), 1e30, np.float32)}, "beyond"),
    "extra_tensor": (None, {"evil": np.zeros(1, np.float32)}, "layer0"),
    "bias_shape": (None, {"layer0.bias": np.zeros(7, np.float32)}, "shapes"),
}


@pytest.mark.parametrize("case", sorted(BAD_POLICIES))
def test_bad_policy_metadata_and_weights_are_refused_at_load(tmp_path, case):
    meta, tensors, needle = BAD_POLICIES[case]
    path = _actor_file(tmp_path, meta, tensors)
    with pytest.raises(PolicyError) as exc:
        MlpActor.load(path)
    msg = str(exc.value)
    assert str(path) in msg and needle in msg and "\n" not in msg, msg


def test_weights_that_overflow_float32_still_act_finitely(tmp_path):
    # Inference runs in float64: within the loader's bounds (|w| <= 1e6, 16 layers of 4096) no
    # product can overflow it, so weights that once gave inf - inf = NaN in float32 now act finitely.
    w0 = np.full((8, 15), 9e5, np.float32)  # within the magnitude bound, but 8 layers overflow float32
    layers = {"layer0.weight": w0, "layer0.bias": np.zeros(8, np.float32)}
    for k in range(1, 7):
        layers[f"layer{k}.weight"] = np.full((8, 8), 9e5, np.float32)
        layers[f"layer{k}.bias"] = np.zeros(8, np.float32)
    last = np.tile(np.float32([9e5, -9e5]), (3, 4))  # inf - inf = NaN
    layers["layer7.weight"], layers["layer7.bias"] = last, np.zeros(3, np.float32)
    path = tmp_path / "overflow.safetensors"
    save_file(layers, str(path), metadata={"format": FORMAT, "obs_dim": "15", "act_dim": "3",
                                            "action_scale_m": "0.1", "policy_hz": "30"})  # fmt: skip
    actor = MlpActor.load(path)
    action = actor.act(np.ones((4, 15), np.float32))
    assert np.isfinite(action).all() and np.abs(action).max() <= 1.0


def test_eval_with_bad_profile_metadata_is_one_line(tmp_path):
    path = _actor_file(tmp_path, {"profile": "env: {pad: [\n"})
    line = error_line(invoke("eval", "--policy", path, "--scenario", "spl", "--episodes", "1"))
    assert str(path) in line and "embedded profile" in line


def test_bundled_and_saved_actors_still_load(tmp_path):
    bundled = Agent.load(BUNDLED_POLICY)
    assert bundled.policy_hz == 30 and 0 < bundled.action_scale_m <= 1
    path = tmp_path / "r.safetensors"
    random_actor(meta=TRAINED_META).save(path)
    assert Agent.load(path).policy_hz == 30


@pytest.mark.parametrize("blob", [b"", b"\x00" * 7, b"\xff" * 8 + b"{}", (4).to_bytes(8, "little") + b"[1]x",
                                  (2).to_bytes(8, "little") + b"{}", b"\x10" + b"\x00" * 7 + b'{"__metadata__": 1}'])
def test_malformed_headers_are_policy_errors(tmp_path, blob):  # fmt: skip
    path = tmp_path / "x.safetensors"
    path.write_bytes(blob)
    with pytest.raises(PolicyError):
        MlpActor.load(path)


@pytest.mark.parametrize("args", [["eval", "--episodes", "abc"], ["train", "--steps", "1.5"], ["eval", "--nope"],
                                  ["check"]])  # fmt: skip
def test_malformed_options_are_one_line_too(args):
    assert "see --help" in error_line(invoke(*args))


def test_report_force_keeps_the_users_own_files(tmp_path):
    runs = tmp_path / "agent"
    assert invoke("eval", "--scenario", "spl", "--episodes", "2", "--seed", "1", "--out", runs).exit_code == 0
    rep = tmp_path / "rep"
    rep.mkdir()
    mine = {"notes.md": "my notes", "data.csv": "a,b\n1,2\n", "README.md": "# mine"}
    for name, text in mine.items():
        (rep / name).write_text(text)
    assert invoke("report", runs, "--out", rep, "--force").exit_code == 0
    assert invoke("report", runs, "--out", rep, "--force").exit_code == 0  # and again, over its own report
    for name, text in mine.items():
        assert (rep / name).read_text() == text
    assert (rep / "report.md").is_file()


def test_eval_force_keeps_a_user_folder_that_looks_like_a_scenario(tmp_path):
    out = tmp_path / "ev"
    thesis = out / "results"
    thesis.mkdir(parents=True)
    (thesis / "summary.json").write_text("{}")
    (thesis / "thesis.tex").write_text("\\chapter{}")
    args = ["eval", "--scenario", "spl", "--episodes", "2", "--seed", "1", "--out", out, "--force"]
    assert invoke(*args).exit_code == 0
    assert invoke(*args[:2], "lmpl", *args[3:]).exit_code == 0  # the old run's spl goes, the user's folder stays
    assert (thesis / "thesis.tex").read_text() == "\\chapter{}"
    assert (out / "lmpl").is_dir() and not (out / "spl").exists()


def test_force_never_overwrites_an_entry_no_run_recorded(tmp_path):
    rep = tmp_path / "rep"
    rep.mkdir()
    (rep / "report.md").write_text("my own report")
    (rep / "figures").mkdir()
    line = error_line(invoke("report", tmp_path / "none", "--out", rep, "--force"))
    assert "report.md" in line or "none" in line
    runs = tmp_path / "agent"
    assert invoke("eval", "--scenario", "spl", "--episodes", "2", "--seed", "1", "--out", runs).exit_code == 0
    line = error_line(invoke("report", runs, "--out", rep, "--force"))
    assert "report.md" in line and "not written here by tornado" in line
    assert (rep / "report.md").read_text() == "my own report"


@pytest.mark.parametrize("name", ["x/../../elsewhere/spl", "../other/spl", "/abs/spl", "..", ".hidden", "a\nb", "a\\b"])
def test_a_scenario_name_in_run_json_never_leaves_the_run_folder(tmp_path, name):
    out = tmp_path / "ev"
    assert invoke("eval", "--scenario", "spl", "--episodes", "2", "--seed", "1", "--out", out).exit_code == 0
    meta = json.loads((out / "run.json").read_text())
    meta["scenarios"] = [name]
    (out / "run.json").write_text(json.dumps(meta))
    before = sorted(str(p) for p in tmp_path.rglob("*"))
    assert "plain folder name" in error_line(invoke("report", out, "--out", tmp_path / "rep"))
    assert "plain folder name" in error_line(invoke("replay", out, "--scenario", name))
    assert sorted(str(p) for p in tmp_path.rglob("*")) == before  # nothing written, inside or outside


def test_a_folder_another_command_is_writing_is_refused_in_one_line(tmp_path):
    import subprocess
    import sys

    out = tmp_path / "ev"
    out.mkdir()
    # Another process holds the folder's lock, as a running `baseline --out ev` does; it says when it has it.
    holder = subprocess.Popen([sys.executable, "-c", (
        "import sys, pathlib; from tornadodrone import outdir; outdir.lock_folder(pathlib.Path(sys.argv[1])); "
        "print('locked', flush=True); sys.stdin.read()"), str(out)],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)  # fmt: skip
    try:
        assert holder.stdout.readline().strip() == "locked"
        line = error_line(invoke("baseline", "--scenario", "spl", "--episodes", "1", "--out", out, "--force"))
        assert "another tornado command" in line and f"pid {holder.pid}" in line
    finally:
        holder.stdin.close()
        holder.wait(timeout=60)
    assert invoke("baseline", "--scenario", "spl", "--episodes", "1", "--out", out, "--force").exit_code == 0


@pytest.mark.parametrize("bad", ["new\nline.yaml", "esc\x1b[31mred.yaml"])
def test_a_path_with_a_control_character_stays_one_escaped_line(tmp_path, bad):
    res = invoke("check", tmp_path / bad)
    line = error_line(res)
    assert "\x1b" not in res.stderr and ("\\n" in line or "\\x1b" in line)


@pytest.mark.parametrize("value", ["0", "-1", "abc", ""])
def test_a_numba_thread_count_it_cannot_start_with_is_one_line(monkeypatch, value):
    monkeypatch.setenv("NUMBA_NUM_THREADS", value)
    line = error_line(invoke("eval", "--scenario", "spl", "--episodes", "1"))
    assert "NUMBA_NUM_THREADS" in line


def test_numba_caches_under_the_temp_folder_when_install_and_home_are_read_only(tmp_path):
    from tornadodrone import numba_cache_dir

    pkg, home = tmp_path / "pkg", tmp_path / "home"
    read_only = lambda p: p not in (pkg, home)  # noqa: E731
    assert numba_cache_dir(pkg, home, tmp_path, writable=read_only).parent == tmp_path
    assert numba_cache_dir(pkg, home, tmp_path, writable=lambda p: p == pkg) is None  # numba's own choice
    assert numba_cache_dir(pkg, home, tmp_path, writable=lambda p: p == home) is None


def test_a_radio_uri_without_a_crazyradio_is_one_line_exit_3(tmp_path):
    profile = yaml.safe_load((Path(__file__).parents[1] / "profiles" / "flight" / "dry-run.yaml").read_text())
    profile["flight"]["uri"] = "radio://0/80/2M"
    path = tmp_path / "radio.yaml"
    path.write_text(yaml.safe_dump(profile))
    res = invoke("fly", "--profile", path, "--out", tmp_path / "flight")
    errors = [ln for ln in res.stderr.splitlines() if ln.startswith("error: ")]
    assert res.exit_code == 3 and "Traceback" not in res.output, res.output
    assert len(errors) == 1 and "radio://0/80/2M: cannot open the link" in errors[0]


def test_a_file_size_limit_names_the_file_it_stopped(tmp_path):
    """`ulimit -f` (or a full disk): the one line names the file the write failed on."""
    import subprocess
    import sys

    def limit() -> None:
        # 2 MB: room for numba's cached kernels (about 1 MB at most), not for 500 episodes' traces.npz (3 MB)
        resource.setrlimit(resource.RLIMIT_FSIZE, (2_000_000, 2_000_000))

    res = subprocess.run([sys.executable, "-m", "tornadodrone.cli", "-q", "eval", "--scenario", "spl", "--episodes",
                          "500", "--seed", "1", "--out", str(tmp_path / "ev")], capture_output=True, text=True,
                         preexec_fn=limit, timeout=600, check=False)  # fmt: skip
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert res.returncode == 74 and len(lines) == 1, res.stderr[-2000:]
    assert str(tmp_path / "ev") in lines[0] and "File too large" in lines[0]


def test_a_resolved_profile_that_cannot_be_written_whole_is_not_written_at_all(tmp_path):
    """A cut profile.yaml would still read as a valid profile, a different one: a full disk leaves none."""
    import subprocess
    import sys

    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (2048, 2048))  # the resolved profile is several kB

    res = subprocess.run([sys.executable, "-m", "tornadodrone.cli", "check", "default", "--resolved", "res.yaml"],
                         cwd=tmp_path, capture_output=True, text=True, preexec_fn=limit, timeout=300,
                         check=False)  # fmt: skip
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert res.returncode == 74 and len(lines) == 1, res.stderr[-2000:]
    assert "res.yaml: File too large" in lines[0]
    assert list(tmp_path.iterdir()) == []  # neither the cut file nor its temporary


def test_a_later_scenario_that_fails_leaves_the_finished_ones_a_run(tmp_path, monkeypatch):
    """A full disk (or any failure) in the second scenario: the first, finished, stays a run that report reads."""
    import errno
    import json

    from tornadodrone.evaluation import suite

    real = suite.run_scenario

    def second_fails(prof, *args, **kwargs):
        if prof.name == "LMPL":
            raise OSError(errno.ENOSPC, "No space left on device", str(tmp_path / "ev" / "lmpl" / "traces.npz"))
        return real(prof, *args, **kwargs)

    monkeypatch.setattr(suite, "run_scenario", second_fails)
    res = invoke("baseline", "--scenario", "spl", "--scenario", "lmpl", "--episodes", "2", "--out", tmp_path / "ev")
    lines = [ln for ln in res.stderr.splitlines() if ln.startswith("error:")]
    assert res.exit_code == 74 and len(lines) == 1 and "traces.npz: No space left on device" in lines[0], res.output
    assert "Traceback" not in res.output
    meta = json.loads((tmp_path / "ev" / "run.json").read_text())
    assert meta["scenarios"] == ["SPL"] and meta["interrupted"]["scenarios_not_run"] == ["LMPL"]
    assert "No space left on device" in meta["interrupted"]["error"]


def test_an_evaluation_whose_traces_cannot_fit_is_refused_before_it_starts(tmp_path):
    from tornadodrone.evaluation.runner import TRACE_BYTES_PER_STEP, machine_memory_bytes

    have = machine_memory_bytes()
    assert have is not None  # Linux says
    profile = tmp_path / "long.yaml"
    profile.write_text("name: LONG\nenv: {episode_s: 3600.0}\n")  # 108 000 policy steps at 30 Hz
    assert 10_000 * 108_000 * TRACE_BYTES_PER_STEP > have / 2
    line = error_line(invoke("baseline", "--scenario", profile, "--episodes", "10000", "--out", tmp_path / "o"))
    assert "GiB of traces" in line and "--episodes" in line
    assert not (tmp_path / "o" / "long").exists()


def test_a_memory_error_anywhere_is_one_line(monkeypatch):
    import tornadodrone.cli as cli

    def explode(*args, **kwargs):
        raise MemoryError

    monkeypatch.setattr(cli, "_load_scenarios", explode)
    line = error_line(invoke("baseline", "--scenario", "spl", "--episodes", "1"))
    assert "not enough memory" in line


@pytest.mark.parametrize("damage", ["nan", "text", "nan-target", "still-time", "int-time"])
def test_nan_or_text_traces_are_one_line_in_report_and_replay(tmp_path, damage):
    out = tmp_path / "ev"
    assert invoke("eval", "--scenario", "spl", "--episodes", "2", "--seed", "1", "--out", out).exit_code == 0
    path = out / "spl" / "traces.npz"
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files}
    if damage == "nan":
        arrays["drone_pos"][0, 0, 0] = np.nan
    elif damage == "nan-target":
        arrays["target"][:] = np.nan
    elif damage == "still-time":
        arrays["t_s"][:] = 0.0
    elif damage == "int-time":  # 0.033 s steps cast to whole seconds: 0, 0, 0, ...
        arrays["t_s"] = arrays["t_s"].astype(np.int64)
    else:
        arrays["pad_pos"] = arrays["pad_pos"].astype(str)
    np.savez(path.with_suffix(""), **arrays)
    line = error_line(invoke("report", out, "--out", tmp_path / "rep"))
    assert str(path) in line and ("NaN" in line or "want numbers" in line or "does not increase" in line)
    assert not (tmp_path / "rep").exists()  # refused before any table was written
    assert str(path) in error_line(invoke("replay", out, "--scenario", "spl"))


@pytest.mark.parametrize(("name", "needle"), [
    (" ", "only spaces"), ("\u00a0\u00a0", "only spaces"),
    ("\U0001f600" * 70, "200 bytes"),  # 70 characters, 280 bytes: a folder name the file system refuses
])  # fmt: skip
def test_a_name_that_makes_no_folder_name_is_refused_at_check(tmp_path, name, needle):
    path = tmp_path / "p.yaml"
    path.write_text(f"name: {json.dumps(name, ensure_ascii=False)}\n", encoding="utf-8")
    with pytest.raises(ProfileError, match=needle) as exc:
        load_profile(path)
    assert str(path) in str(exc.value) and "name:" in str(exc.value)


@pytest.mark.parametrize(("text", "needles"), [
    ("name: no\n", ("name:", "got False", "quote it")),  # YAML 1.1 reads an unquoted no as false
    ("name: x\nseed: 1e3\n", ("seed:", "got '1e3'", "1.0e+3")),  # ... and 1e3 as text
    ("name: x\nenv: {policy_hz: 30.5}\n", ("env.policy_hz:", "got 30.5")),
    # pydantic's lax float reads true as 1.0: an unquoted yes must not become a 1 m pad
    ("name: x\nenv: {pad: {size_m: yes}}\n", ("env.pad.size_m:", "want a number, got True", "yes/no")),
    ("name: x\nenv: {pad: {speed_mps: [0.1, on]}}\n", ("env.pad.speed_mps:", "got True")),
    ("name: x\nemulate: {port: off}\n", ("emulate.port:", "got False")),
])  # fmt: skip
def test_a_wrongly_typed_value_says_what_yaml_read(tmp_path, text, needles):
    path = tmp_path / "p.yaml"
    path.write_text(text)
    with pytest.raises(ProfileError) as exc:
        load_profile(path)
    for needle in needles:
        assert needle in str(exc.value), str(exc.value)
    assert "\n" not in str(exc.value)


@pytest.mark.parametrize("command", ["eval", "baseline", "train"])
def test_a_refused_out_folder_is_left_as_it_was_without_a_lock_file(tmp_path, command):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("my notes\n")
    args = {"eval": ["eval", "--scenario", "spl", "--episodes", "1"],
            "baseline": ["baseline", "--scenario", "spl", "--episodes", "1"],
            "train": ["train", "--steps", "10"]}[command]  # fmt: skip
    assert "already holds files" in error_line(invoke(*args, "--out", out))
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]


def test_a_scenario_named_as_the_run_folders_own_file_is_refused_before_it_flies(tmp_path):
    (tmp_path / "r.yaml").write_text('name: "Run.JSON"\n')
    line = error_line(invoke("eval", "--scenario", tmp_path / "r.yaml", "--episodes", "1", "--out", tmp_path / "o"))
    assert "r.yaml" in line and "the run folder's own file" in line and not (tmp_path / "o").exists()


def test_report_out_inside_an_input_run_is_refused(tmp_path):
    out = tmp_path / "ev"
    assert invoke("eval", "--scenario", "spl", "--episodes", "1", "--seed", "1", "--out", out).exit_code == 0
    before = sorted(p.relative_to(out) for p in out.rglob("*"))
    line = error_line(invoke("report", out, "--out", out / "spl", "--force"))
    assert "lies inside the input folder" in line
    assert sorted(p.relative_to(out) for p in out.rglob("*")) == before


def test_replay_out_does_not_overwrite_a_file_without_force(tmp_path):
    run = tmp_path / "ev"
    assert invoke("eval", "--scenario", "spl", "--episodes", "1", "--seed", "1", "--out", run).exit_code == 0
    keep = tmp_path / "keep.gif"
    keep.write_text("precious\n")
    assert "pass --force" in error_line(invoke("replay", run, "--scenario", "spl", "--out", keep))
    assert keep.read_text() == "precious\n"
    res = invoke("replay", run, "--scenario", "spl", "--out", keep, "--force", "--fps", "2")
    assert res.exit_code == 0 and keep.read_bytes()[:3] == b"GIF"


@pytest.mark.parametrize(("edit", "needle"), [
    (("    scenario: lmpl", "    scenario: nosuch"), "nosuch: no such scenario"),
    (("  uri: udp://127.0.0.1:19850", "  uri: udp://127.0.0.1:70000"), "flight.uri"),
])  # fmt: skip
def test_check_refuses_a_flight_profile_that_fly_would_refuse(tmp_path, edit, needle):
    text = (ROOT / "profiles" / "flight" / "dry-run.yaml").read_text()
    assert edit[0] in text
    (tmp_path / "f.yaml").write_text(text.replace(edit[0], edit[1]))
    assert needle in error_line(invoke("check", tmp_path / "f.yaml"))
    ok = invoke("check", "flight/dry-run")
    assert ok.exit_code == 0 and "a dry run of lmpl" in ok.output


def test_train_refuses_a_flight_profile_that_would_train_on_defaults(tmp_path):
    line = error_line(invoke("train", "--profile", ROOT / "profiles" / "flight" / "dry-run.yaml",
                             "--out", tmp_path / "t"))  # fmt: skip
    assert "dry-run.yaml: a flight profile" in line and not (tmp_path / "t").exists()


@pytest.mark.parametrize("text, needle", [("base: calibrated\nbogus: 1\n", "bogus: unknown field"),
                                          ("mocap_noise_m: -1\n", "mocap_noise_m: Input should be greater")])
def test_a_bad_calibrate_realism_names_its_field(tmp_path, text, needle):
    realism = tmp_path / "re.yaml"
    realism.write_text(text)
    flight = ROOT / "tests" / "data" / "nanobench" / "B2_circle_slow_rep1.csv.gz"
    line = error_line(invoke("calibrate", flight, "--realism", realism, "--out", tmp_path / "c"))
    assert f"--realism {realism}: {needle}" in line and "pydantic" not in line


@pytest.mark.parametrize("args, needle", [(("--port", "65536"), "--port must be in [0, 65535]"),
                                          (("--controller", "foo"), "--controller foo: not an onboard controller")])
def test_a_bad_emulate_option_names_the_option_not_the_profile(args, needle):
    line = error_line(invoke("emulate", *args))
    assert needle in line and "emulator.yaml" not in line


def test_check_refuses_a_flight_profile_whose_policy_file_is_missing(tmp_path):
    prof = tmp_path / "f.yaml"
    prof.write_text('name: f\nflight: {uri: "udp://127.0.0.1:19850", policy: nothere.safetensors, mocap: {type: sim}, '
                    "emulator: {scenario: spl}}\n")  # fmt: skip
    line = error_line(invoke("check", prof))
    assert line == "error: flight.policy: nothere.safetensors: policy file not found"
