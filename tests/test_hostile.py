"""A hostile user's battery: every command, fed bad or clumsy input from an empty folder.

Each case asserts the documented exit code, ONE stderr line starting ``error:`` that names the
offending file, field or option, no traceback anywhere, and that nothing already on disk was
changed (a refused run leaves an existing run folder byte for byte as it was).

Commands that could start serving, flying or a Ray cluster if a bad input slipped through (fly,
emulate, sweep) run in a process of their own with a timeout (forked from a server that has imported
the CLI: :mod:`forked_cli`); the rest run in-process through CliRunner.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import warnings
from pathlib import Path

import forked_cli
import numpy as np
import pandas as pd
import pytest
from safetensors import safe_open
from safetensors.numpy import save_file
from signalled import default_sigint, signal_on_line
from typer.testing import CliRunner

from tornadodrone.cli import app
from tornadodrone.policy.actor import FORMAT, random_actor
from tornadodrone.policy.agent import training_meta
from tornadodrone.profiles import Profile

# The battery runs several hundred commands: `make test-fast` leaves them to `make test`.
pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
SUBPROCESS = {"fly", "emulate", "sweep"}
TRAINED_META = {k: v for k, v in training_meta(Profile()).items() if k not in ("obs_dim", "act_dim")}


# --- the harness --------------------------------------------------------------------------------


def snapshot(root: Path) -> dict[str, str]:
    """Every file under ``root`` -> a hash of its bytes (folders as "dir", pipes as "special")."""
    out = {}
    for p in sorted(root.rglob("*")):
        rel = str(p.relative_to(root))
        if p.is_symlink() or not p.exists():
            out[rel] = "link"
        elif p.is_dir():
            out[rel] = "dir"
        elif not p.is_file():  # a pipe: reading it would wait for a writer
            out[rel] = "special"
        else:
            out[rel] = hashlib.sha1(p.read_bytes()).hexdigest()
    return out


def run_cli(args: list, cwd: Path, timeout_s: float = 60.0) -> tuple[int, str, str]:
    """Run ``tornado ARGS`` from ``cwd``: (exit code, stdout, stderr)."""
    args = [str(a) for a in args]
    if args[0] in SUBPROCESS:
        env = {**os.environ, "PYTHONPATH": str(ROOT), "RAY_ADDRESS": ""}
        return forked_cli.run(args, cwd, env, timeout_s)
    old = Path.cwd()
    os.chdir(cwd)
    try:
        res = CliRunner().invoke(app, args)
    finally:
        os.chdir(old)
    if res.exception is not None and not isinstance(res.exception, SystemExit):
        import traceback

        tb = "".join(traceback.format_exception(res.exception))
        return 1, res.stdout, res.stderr + "\nTraceback (in-process)\n" + tb
    return res.exit_code, res.stdout, res.stderr


def refused(tmp: Path, args: list, needles: tuple[str, ...] = (), code: int = 2, keep: Path | None = None,
            absent: tuple[str, ...] = ("o",)) -> str:  # fmt: skip
    """Assert ``args`` is refused from ``tmp`` with ``code``, one error line holding every needle, nothing lost."""
    keep = keep or tmp
    before = snapshot(keep)
    rc, out, err = run_cli(args, tmp)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert "Traceback" not in out + err, out + err
    assert rc == code, (rc, out, err)
    assert len(lines) == 1 and lines[0].startswith("error:"), err
    for needle in needles:
        assert str(needle).lower() in lines[0].lower(), (needle, lines[0])
    after = snapshot(keep)
    lost = {k: v for k, v in before.items() if after.get(k) != v}
    assert not lost, f"changed or lost: {sorted(lost)[:5]}"
    for name in absent:
        assert not (tmp / name).exists() or (tmp / name).exists() == (name in before), f"{name} was created"
    return lines[0]


def actor_file(path: Path, meta: dict | None = None, tensors: dict | None = None) -> Path:
    """A small random actor with the metadata of a trained one, changed by ``meta`` (None deletes)."""
    base = random_actor(hidden=(8,), seed=1, meta=TRAINED_META)
    t = {}
    for k, (wt, b) in enumerate(base.weights):
        t[f"layer{k}.weight"], t[f"layer{k}.bias"] = np.ascontiguousarray(wt.T), b
    full = {k: v for k, v in {**base.meta, "format": FORMAT, **(meta or {})}.items() if v is not None}
    save_file({**t, **(tensors or {})}, str(path), metadata=full)
    return path


# --- run folders made once ----------------------------------------------------------------------


@pytest.fixture(scope="session")
def baseline_run(tmp_path_factory) -> Path:
    """A real two-episode SPL baseline run folder (copied, never changed, by the tests)."""
    folder = tmp_path_factory.mktemp("made") / "bl"
    rc, out, err = run_cli(["baseline", "--scenario", "spl", "--episodes", "2", "--seed", "1", "--out", folder],
                           folder.parent)  # fmt: skip
    assert rc == 0, out + err
    return folder


@pytest.fixture
def run_copy(tmp_path, baseline_run) -> Path:
    dst = tmp_path / "run"
    shutil.copytree(baseline_run, dst)
    return dst


# --- bad YAML at every position a profile is read -----------------------------------------------

BAD_YAML: dict[str, tuple[bytes, str]] = {
    "binary": (bytes(range(256)) * 4, ""),
    "latin1": ("name: caf\xe9\n".encode("latin-1"), "UTF-8"),
    "huge": (b"# " + b"x" * (2 << 20) + b"\n", "larger"),
    "deep_block": (("x:\n" + "".join("  " * i + "a:\n" for i in range(1, 100))).encode(), "nest"),
    "deep_flow": (b"x: " + b"[" * 50_000 + b"]" * 50_000 + b"\n", "nest"),
    "alias": (b"env: &e {}\nbaseline: *e\n", "alias"),
    "not_mapping": (b"- 1\n- 2\n", "mapping"),
    "scalar": (b"42\n", "mapping"),
    "bad_syntax": (b"env: [1, 2\n", "YAML"),
    "typo": (b"name: x\ntrian:\n  steps: 5\n", "trian"),
    "nan": (b"env:\n  episode_s: .nan\n", "episode_s"),
    "python_tag": (b'x: !!python/object/apply:os.system ["echo pwned"]\n', ""),
    "nul_bytes": (b"name: a\x00b\n", ""),
    "tab_indent": (b"env:\n\tphysics_hz: 240\n", ""),
    "huge_integer": (b"seed: " + b"1" * 4301 + b"\n", "digits"),  # Python converts at most 4300
    "merge_key": (b"seed: 1\n<<: {seed: 7}\n", "merge"),  # would slip a second seed past the duplicate check
}


def _flight_with(scenario_line: str) -> str:
    return f"name: f\nflight:\n  uri: udp://127.0.0.1:1\n  emulator:\n    scenario: {scenario_line}\n"


# Each position: (args given the bad file's path, whether the bad file's name must be in the line).
POSITIONS = {
    "check": lambda p: ["check", p],
    "eval_scenario": lambda p: ["eval", "--scenario", p, "--episodes", "1", "--out", "o"],
    "baseline_scenario": lambda p: ["baseline", "--scenario", p, "--episodes", "1", "--out", "o"],
    "train_profile": lambda p: ["train", "--profile", p, "--steps", "10", "--out", "o"],
    "fly_profile": lambda p: ["fly", "--profile", p, "--out", "o"],
    "emulate_profile": lambda p: ["emulate", "--profile", p, "--port", "0"],
    "emulate_scenario": lambda p: ["emulate", "--scenario", p, "--port", "0"],
    "sweep_profile": lambda p: ["sweep", "--profile", p, "--out", "o"],
}


@pytest.mark.parametrize("content", sorted(BAD_YAML))
@pytest.mark.parametrize("position", sorted(POSITIONS))
def test_bad_yaml_at_every_position(tmp_path, position, content):
    data, needle = BAD_YAML[content]
    bad = tmp_path / "bad.yaml"
    bad.write_bytes(data)
    if position == "sweep_profile" and content in ("typo", "nan"):
        needle = ""  # the sweep schema names its first problem: the missing `base`
    refused(tmp_path, POSITIONS[position](bad), ("bad.yaml", needle))


@pytest.mark.parametrize("content", sorted(BAD_YAML))
def test_bad_yaml_as_a_sweep_base(tmp_path, content):
    data, needle = BAD_YAML[content]
    (tmp_path / "bad.yaml").write_bytes(data)
    (tmp_path / "s.yaml").write_text("name: s\nbase: bad.yaml\nsteps: 10\nseeds: [1]\nsearch: {method: grid}\n")
    refused(tmp_path, ["sweep", "--profile", "s.yaml", "--out", "o"], ("bad.yaml",))


@pytest.mark.parametrize("content", sorted(BAD_YAML))
def test_bad_yaml_as_a_flight_scenario(tmp_path, content):
    data, needle = BAD_YAML[content]
    (tmp_path / "bad.yaml").write_bytes(data)
    (tmp_path / "f.yaml").write_text(_flight_with(str(tmp_path / "bad.yaml")))
    refused(tmp_path, ["fly", "--profile", "f.yaml", "--out", "o"], ("bad.yaml",), absent=())  # log folder first


TEXT_YAML = {k: v for k, v in BAD_YAML.items() if k not in ("binary", "latin1", "huge", "nul_bytes")}


@pytest.mark.parametrize("content", sorted(TEXT_YAML))
@pytest.mark.parametrize("command", ["eval", "fly"])
def test_bad_yaml_embedded_in_an_actor_file(tmp_path, command, content):
    data, _ = TEXT_YAML[content]
    actor = actor_file(tmp_path / "a.safetensors", {"profile": data.decode()})
    args = [command, "--policy", actor, "--out", "o"] + (["--scenario", "spl", "--episodes", "1"] if command == "eval"
                                                         else ["--profile", "dry-run"])  # fmt: skip
    refused(tmp_path, args, ("a.safetensors", "embedded profile"))


@pytest.mark.parametrize("content", sorted(BAD_YAML))
@pytest.mark.parametrize("command", ["report", "replay"])
def test_bad_profile_yaml_inside_a_run_folder(tmp_path, run_copy, command, content):
    (run_copy / "spl" / "profile.yaml").write_bytes(BAD_YAML[content][0])
    args = ["report", run_copy, "--out", "o"] if command == "report" else ["replay", run_copy, "--scenario", "spl",
                                                                            "--out", "o/x.gif"]  # fmt: skip
    refused(tmp_path, args, ("profile.yaml",))


@pytest.mark.parametrize("command", ["check", "eval", "baseline", "train", "fly", "emulate", "sweep"])
@pytest.mark.parametrize("what", ["missing", "folder", "fifo", "empty_id", "unknown_id"])
def test_profile_or_scenario_that_is_not_a_file(tmp_path, command, what):
    target = {"missing": str(tmp_path / "nope.yaml"), "folder": str(tmp_path), "fifo": str(tmp_path / "pipe.yaml"),
              "empty_id": "", "unknown_id": "no-such-thing"}[what]  # fmt: skip
    if what == "fifo":  # reading it would wait for a writer forever
        os.mkfifo(target)
    args = {
        "check": ["check", target],
        "eval": ["eval", "--scenario", target, "--episodes", "1", "--out", "o"],
        "baseline": ["baseline", "--scenario", target, "--episodes", "1", "--out", "o"],
        "train": ["train", "--profile", target, "--steps", "10", "--out", "o"],
        "fly": ["fly", "--profile", target, "--out", "o"],
        "emulate": ["emulate", "--profile", target, "--port", "0"],
        "sweep": ["sweep", "--profile", target, "--out", "o"],
    }[command]
    refused(tmp_path, args, () if what == "empty_id" else (Path(target).name,) + (("not a regular file",)
                                                                                if what == "fifo" else ()))  # fmt: skip


@pytest.mark.parametrize("command", ["check", "replay", "emulate"])
def test_a_named_pipe_as_an_output_or_state_file_is_refused_not_waited_on(tmp_path, run_copy, command):
    os.mkfifo(tmp_path / "pipe.gif")  # opening it to write would wait for a reader forever
    args = {"check": ["check", "scenarios/spl", "--resolved", "pipe.gif"],
            "replay": ["replay", run_copy, "--scenario", "spl", "--out", "pipe.gif"],
            "emulate": ["emulate", "--port", "0", "--state", "pipe.gif"]}[command]  # fmt: skip
    refused(tmp_path, args, ("pipe.gif", "not a regular file"))


def test_a_run_folder_whose_name_is_not_utf8_is_reported_under_a_readable_name(tmp_path, run_copy):
    name = os.fsdecode(b"run\xff")  # what Python makes of a folder name that is not UTF-8: a surrogate
    run_copy.rename(tmp_path / name)
    rc, out, err = run_cli(["report", name, "--out", os.fsdecode(b"rep\xfe")], tmp_path, timeout_s=300)
    assert rc == 0, err
    text = (tmp_path / os.fsdecode(b"rep\xfe") / "report.md").read_text()
    assert "`run\ufffd`" in text and "run\ufffd: ekf-pid" in text


@pytest.mark.parametrize("command", ["report", "check", "resume"])
def test_a_loop_of_symbolic_links_is_one_line(tmp_path, command):
    (tmp_path / "a").symlink_to(tmp_path / "b")
    (tmp_path / "b").symlink_to(tmp_path / "a")
    args = {"report": ["report", "a", "--out", "o"], "check": ["check", "scenarios/spl", "--resolved", "a"],
            "resume": ["train", "--resume", "a", "--out", "a"]}[command]  # fmt: skip
    refused(tmp_path, args, ("symbolic links",))


@pytest.mark.parametrize("link", ["loop", "dangling"])
@pytest.mark.parametrize("command", ["eval", "check", "train"])
def test_a_policy_or_profile_that_is_a_broken_link_says_so(tmp_path, command, link):
    if link == "loop":
        (tmp_path / "a").symlink_to(tmp_path / "b")
        (tmp_path / "b").symlink_to(tmp_path / "a")
    else:
        (tmp_path / "a").symlink_to(tmp_path / "gone.yaml")
    args = {"eval": ["eval", "--policy", "a", *QUICK], "check": ["check", "a"],
            "train": ["train", "--profile", "a", "--out", "o"]}[command]  # fmt: skip
    refused(tmp_path, args, ("a:", "a loop of symbolic links" if link == "loop" else "gone.yaml, which does not exist"))


@pytest.mark.parametrize("out", ["f/x.gif", "f/sub/x.gif"])
def test_a_file_in_the_way_of_an_output_folder_is_named(tmp_path, run_copy, out):
    (tmp_path / "f").write_text("a file, not a folder\n")
    refused(tmp_path, ["replay", run_copy, "--scenario", "spl", "--out", out], ("f: a file where a folder is needed",))


@pytest.mark.parametrize("command", ["report", "replay"])
def test_a_named_pipe_as_a_run_folders_profile(tmp_path, run_copy, command):
    (run_copy / "spl" / "profile.yaml").unlink()
    os.mkfifo(run_copy / "spl" / "profile.yaml")
    args = ["report", run_copy, "--out", "o"] if command == "report" else ["replay", run_copy, "--scenario", "spl",
                                                                            "--out", "o/x.gif"]  # fmt: skip
    refused(tmp_path, args, ("profile.yaml", "not a regular file"))


def test_an_empty_profile_is_refused_by_every_command(tmp_path):
    (tmp_path / "e.yaml").write_text("# nothing but a comment\n")
    for args in (["fly", "--profile", "e.yaml", "--out", "o"], ["sweep", "--profile", "e.yaml", "--out", "o"],
                 ["eval", "--scenario", "e.yaml", "--episodes", "1", "--out", "o"], ["check", "e.yaml"]):
        refused(tmp_path, args, ("e.yaml", "empty", "no settings"))


# --- option values ------------------------------------------------------------------------------

QUICK = ["--scenario", "spl", "--out", "o"]
BAD_OPTIONS = {
    "eval_episodes_0": (["eval", "--episodes", "0", *QUICK], "--episodes"),
    "eval_episodes_neg": (["eval", "--episodes", "-1", *QUICK], "--episodes"),
    "eval_episodes_huge": (["eval", "--episodes", "99999999999999999999", *QUICK], "--episodes"),
    "eval_episodes_nan": (["eval", "--episodes", "nan", *QUICK], "--episodes"),
    "eval_episodes_inf": (["eval", "--episodes", "inf", *QUICK], "--episodes"),
    "eval_episodes_empty": (["eval", "--episodes", "", *QUICK], "--episodes"),
    "eval_seed_neg": (["eval", "--seed", "-1", *QUICK], "--seed"),
    "eval_seed_huge": (["eval", "--seed", str(2**64), *QUICK], "--seed"),
    "eval_seed_text": (["eval", "--seed", "abc", *QUICK], "--seed"),
    "eval_workers_0": (["eval", "--workers", "0", *QUICK], "--workers"),
    "eval_workers_neg": (["eval", "--workers", "-1", *QUICK], "--workers"),
    "eval_workers_text": (["eval", "--workers", "abc", *QUICK], "--workers"),
    "eval_workers_huge": (["eval", "--workers", "100000", *QUICK], "--workers"),
    "eval_physics_bad": (["eval", "--physics", "quantum", *QUICK], "--physics"),
    "eval_physics_empty": (["eval", "--physics", "", *QUICK], "--physics"),
    "eval_gui_numpy": (["eval", "--gui", *QUICK], "--gui"),
    "eval_scenario_empty": (["eval", "--scenario", "", "--out", "o"], "scenario"),
    "eval_scenario_comma": (["eval", "--scenario", "spl,,", "--out", "o"], "scenario"),
    "baseline_episodes_0": (["baseline", "--episodes", "0", *QUICK], "--episodes"),
    "baseline_episodes_big": (["baseline", "--episodes", "100001", *QUICK], "--episodes"),
    "baseline_seed_float": (["baseline", "--seed", "1.5", *QUICK], "--seed"),
    "baseline_workers_0": (["baseline", "--workers", "0", *QUICK], "--workers"),
    "baseline_workers_pybullet": (["baseline", "--workers", "2", "--physics", "pybullet", *QUICK], "--workers"),
    "train_steps_0": (["train", "--steps", "0", "--out", "o"], "--steps"),
    "train_steps_neg": (["train", "--steps", "-5", "--out", "o"], "--steps"),
    "train_steps_huge": (["train", "--steps", "1000000000000000", "--out", "o"], "--steps"),
    "train_steps_float": (["train", "--steps", "1e3", "--out", "o"], "--steps"),
    "train_seed_neg": (["train", "--seed", "-1", "--out", "o"], "--seed"),
    "train_seed_huge": (["train", "--seed", str(2**33), "--out", "o"], "--seed"),
    "replay_fps_0": (["replay", "run", "--scenario", "spl", "--fps", "0"], "--fps"),
    "replay_fps_neg": (["replay", "run", "--scenario", "spl", "--fps", "-1"], "--fps"),
    "replay_fps_nan": (["replay", "run", "--scenario", "spl", "--fps", "nan"], "--fps"),
    "replay_fps_inf": (["replay", "run", "--scenario", "spl", "--fps", "inf"], "--fps"),
    "replay_fps_huge": (["replay", "run", "--scenario", "spl", "--fps", "1e300"], "--fps"),
    "replay_fps_tiny": (["replay", "run", "--scenario", "spl", "--fps", "1e-320"], "--fps"),
    "replay_episode_text": (["replay", "run", "--scenario", "spl", "--episode", "x"], "--episode"),
    "replay_no_scenario": (["replay", "run"], "--scenario"),
    "report_format_bad": (["report", "run", "--out", "o", "--format", "pdf"], "pdf"),
    "report_format_empty": (["report", "run", "--out", "o", "--format", ""], "--format"),
    "report_no_runs": (["report", "--out", "o"], "RUNS"),
    "emulate_port_70000": (["emulate", "--port", "70000"], "port"),
    "emulate_port_neg": (["emulate", "--port", "-1"], "port"),
    "emulate_port_text": (["emulate", "--port", "abc"], "--port"),
    "emulate_controller_bad": (["emulate", "--controller", "nope", "--port", "0"], "controller"),
    "emulate_controller_empty": (["emulate", "--controller", "", "--port", "0"], "controller"),
    "emulate_scenario_empty": (["emulate", "--scenario", "", "--port", "0"], "scenario"),
    "emulate_scenario_all": (["emulate", "--scenario", "all", "--port", "0"], "scenario"),
    "fly_pad_bad": (["fly", "--pad", "laser", "--out", "o"], "laser"),
    "fly_pad_empty": (["fly", "--pad", "", "--out", "o"], "pad"),
    "sweep_none": (["sweep"], "--profile"),
    "sweep_both": (["sweep", "--profile", "x.yaml", "--resume", "y"], "--profile"),
    "sweep_resume_missing": (["sweep", "--resume", "nope"], "nope"),
    "check_resolved_folder": (["check", "default", "--resolved", "."], "."),
    "bench_unknown_option": (["bench", "--quick", "--n", "5"], "--n"),
    "unknown_command": (["fli"], "fli"),
    "eval_out_empty": (["eval", "--scenario", "spl", "--episodes", "1", "--out", ""], "--out"),
    "baseline_out_equals_empty": (["baseline", "--scenario", "spl", "--episodes", "1", "--out="], "--out"),
    "train_out_empty": (["train", "--steps", "10", "--out", ""], "--out"),
    "report_out_empty": (["report", "run", "--out", ""], "--out"),
}


@pytest.mark.parametrize("case", sorted(BAD_OPTIONS))
def test_bad_option_values(tmp_path, run_copy, case):
    args, needle = BAD_OPTIONS[case]
    refused(tmp_path, args, (needle,))


# --- output paths -------------------------------------------------------------------------------


def _out_targets(tmp: Path) -> dict[str, Path]:
    (tmp / "afile").write_text("keep me")
    ro = tmp / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    return {"file": tmp / "afile", "inside_file": tmp / "afile" / "sub", "too_long": tmp / ("x" * 300),
            "deep_too_long": tmp / "/".join(["y" * 200] * 25), "read_only": ro / "sub"}  # fmt: skip


OUT_COMMANDS = {
    "eval": lambda o: ["eval", "--scenario", "spl", "--episodes", "1", "--out", o],
    "baseline": lambda o: ["baseline", "--scenario", "spl", "--episodes", "1", "--out", o],
    "train": lambda o: ["train", "--steps", "10", "--out", o],
    "report": lambda o: ["report", "run", "--out", o],
    "replay": lambda o: ["replay", "run", "--scenario", "spl", "--out", Path(o) / "x.gif"],
    "fly": lambda o: ["fly", "--out", o],
    "sweep": lambda o: ["sweep", "--profile", "seeds", "--out", o],
    "check": lambda o: ["check", "default", "--resolved", Path(o) / "r.yaml"],
}


@pytest.mark.parametrize("where", ["file", "inside_file", "too_long", "deep_too_long", "read_only"])
@pytest.mark.parametrize("command", sorted(OUT_COMMANDS))
def test_output_path_that_cannot_be_written(tmp_path, run_copy, command, where):
    if where == "read_only" and os.geteuid() == 0:
        pytest.skip("root writes into a mode-555 folder")
    target = _out_targets(tmp_path)[where]
    try:
        refused(tmp_path, OUT_COMMANDS[command](target))
    finally:
        (tmp_path / "ro").chmod(0o755)
    assert (tmp_path / "afile").read_text() == "keep me"


@pytest.mark.parametrize("command", ["eval", "baseline", "train"])
def test_existing_run_folder_is_left_untouched(tmp_path, run_copy, command):
    args = OUT_COMMANDS[command](run_copy)
    refused(tmp_path, args, (str(run_copy.name),), keep=run_copy)


def test_existing_report_folder_is_left_untouched(tmp_path, run_copy):
    rep = tmp_path / "rep"
    rep.mkdir()
    (rep / "report.md").write_text("old")
    refused(tmp_path, ["report", run_copy, "--out", rep], ("--force",), keep=rep)


# --- run folders for report and replay ----------------------------------------------------------


def _csv(run: Path) -> Path:
    return run / "spl" / "episodes.csv"


def _mutate(run: Path, how: str) -> None:
    csv = _csv(run)
    if how == "empty_folder":
        shutil.rmtree(run)
        run.mkdir()
    elif how == "no_run_json":
        (run / "run.json").unlink()
    elif how == "run_json_empty":
        (run / "run.json").write_text("")
    elif how == "run_json_garbage":
        (run / "run.json").write_bytes(b"\xff\xfe{garbage")
    elif how == "run_json_list":
        (run / "run.json").write_text("[1, 2]")
    elif how == "run_json_nan":
        meta = json.loads((run / "run.json").read_text())
        (run / "run.json").write_text(json.dumps(meta).replace('"seed": 1', '"seed": NaN'))
    elif how == "run_json_more_episodes":
        meta = json.loads((run / "run.json").read_text())
        meta["episodes"]["SPL"] = 50
        (run / "run.json").write_text(json.dumps(meta))
    elif how == "run_json_is_folder":
        (run / "run.json").unlink()
        (run / "run.json").mkdir()
    elif how == "csv_missing":
        csv.unlink()
    elif how == "csv_empty":
        csv.write_text("")
    elif how == "csv_header_only":
        csv.write_text(csv.read_text().splitlines()[0] + "\n")
    elif how == "csv_truncated":
        text = csv.read_text()
        csv.write_text(text[: len(text) - 15])
    elif how == "csv_text_in_numbers":
        lines = csv.read_text().splitlines()
        cells = lines[1].split(",")
        cells[-1] = "lots"
        cells[1] = "lots"
        csv.write_text("\n".join([lines[0], ",".join(cells), *lines[2:]]) + "\n")
    elif how == "csv_binary":
        csv.write_bytes(bytes(range(256)) * 8)
    elif how == "csv_is_folder":
        csv.unlink()
        csv.mkdir()
    elif how == "summary_missing":
        (run / "spl" / "summary.json").unlink()
    elif how == "summary_nan":
        (run / "spl" / "summary.json").write_text('{"success_rate": NaN}')
    elif how == "summary_garbage":
        (run / "spl" / "summary.json").write_text("{")
    elif how == "traces_missing":
        (run / "spl" / "traces.npz").unlink()
    elif how == "traces_garbage":
        (run / "spl" / "traces.npz").write_bytes(b"PK\x03\x04 not a zip at all")
    elif how == "traces_wrong_shape":
        with np.load(run / "spl" / "traces.npz") as z:
            d = {k: z[k] for k in z.files}
        for k in d:
            d[k] = d[k].reshape(-1)[:5]
        np.savez(run / "spl" / "traces.npz", **d)
    elif how == "traces_pickle":
        np.savez(run / "spl" / "traces.npz", pos=np.array([{"a": 1}], dtype=object))
    elif how in ("run_json_guidance_text", "run_json_seed_overflow", "run_json_zero_residual_text"):
        text = (run / "run.json").read_text()
        meta = json.loads(text)
        if how == "run_json_guidance_text":
            meta["guidance_changes"] = "abc"
        elif how == "run_json_zero_residual_text":
            meta["zero_residual"] = "yes"
        text = json.dumps(meta)
        if how == "run_json_seed_overflow":
            text = text.replace('"seed": 1', '"seed": 1e999')  # json reads it as inf
        (run / "run.json").write_text(text)
    elif how == "csv_short_row":
        lines = csv.read_text().splitlines()
        csv.write_text("\n".join([lines[0], lines[1].rsplit(",", 3)[0], *lines[2:]]) + "\n")
    elif how in ("csv_offset_huge", "csv_offset_bool", "csv_fraction_50", "csv_column_twice"):
        df = pd.read_csv(csv)
        if how == "csv_offset_huge":
            df.loc[0, "touchdown_offset_cm"] = 1e308
        elif how == "csv_offset_bool":
            df["touchdown_offset_cm"] = df["touchdown_offset_cm"].notna()
        elif how == "csv_fraction_50":
            df.loc[0, "wind_fraction"] = 50.0
        else:
            df.insert(len(df.columns), "seed ", df["seed"])
        text = df.to_csv(index=False)
        csv.write_text(text.replace(",seed \n", ",seed\n", 1) if how == "csv_column_twice" else text)
    elif how == "scenario_folder_missing":
        shutil.rmtree(run / "spl")
    elif how == "profile_missing":
        (run / "spl" / "profile.yaml").unlink()
    else:  # pragma: no cover
        raise AssertionError(how)


RUN_DAMAGE = ["empty_folder", "no_run_json", "run_json_empty", "run_json_garbage", "run_json_list", "run_json_nan",
              "run_json_more_episodes", "run_json_is_folder", "csv_missing", "csv_empty", "csv_header_only",
              "csv_truncated", "csv_text_in_numbers", "csv_binary", "csv_is_folder", "summary_missing", "summary_nan",
              "summary_garbage", "scenario_folder_missing", "run_json_guidance_text", "run_json_seed_overflow",
              "run_json_zero_residual_text", "csv_offset_huge", "csv_offset_bool", "csv_fraction_50",
              "csv_column_twice", "csv_short_row"]  # fmt: skip
TRACE_DAMAGE = ["profile_missing", "traces_missing", "traces_garbage", "traces_wrong_shape", "traces_pickle"]


@pytest.mark.parametrize("how", RUN_DAMAGE + TRACE_DAMAGE)
def test_report_on_a_damaged_run_folder(tmp_path, run_copy, how):
    _mutate(run_copy, how)
    refused(tmp_path, ["report", run_copy, "--out", "o"], ("run",))


def test_an_episodes_csv_of_a_header_only_says_it_has_no_episodes(tmp_path, run_copy):
    _mutate(run_copy, "csv_header_only")
    refused(tmp_path, ["report", run_copy, "--out", "o"], ("episodes.csv: no episodes (a header and no rows)",))


@pytest.mark.parametrize("how", RUN_DAMAGE + TRACE_DAMAGE)
def test_replay_on_a_damaged_run_folder(tmp_path, run_copy, how):
    _mutate(run_copy, how)
    refused(tmp_path, ["replay", run_copy, "--scenario", "spl", "--out", "o/x.gif"], ("run",))


@pytest.mark.parametrize("args, needle", [
    (["--episode", "99999"], "99999"), (["--episode", "-1"], "-1"), (["--episode", "2"], "2"),
    (["--scenario", "lmpl"], "lmpl"), (["--scenario", ""], "scenario"), (["--scenario", "../spl"], "spl"),
])  # fmt: skip
def test_replay_of_an_episode_or_scenario_not_in_the_run(tmp_path, run_copy, args, needle):
    base = ["replay", run_copy, "--out", "o/x.gif"]
    if "--scenario" not in args:
        base += ["--scenario", "spl"]
    refused(tmp_path, base + args, (needle,))


@pytest.mark.parametrize("what", ["missing", "a_file", "empty_folder"])
@pytest.mark.parametrize("command", ["report", "replay"])
def test_report_and_replay_on_something_that_is_not_a_run(tmp_path, command, what):
    target = tmp_path / "thing"
    if what == "a_file":
        target.write_text("x")
    elif what == "empty_folder":
        target.mkdir()
    args = ["report", target, "--out", "o"] if command == "report" else ["replay", target, "--scenario", "spl"]
    refused(tmp_path, args, ("thing",))


@pytest.mark.parametrize("out", ["the_run", "its_parent"])
def test_report_into_the_run_it_reads_is_refused_even_with_force(tmp_path, run_copy, out):
    """--force removes what the folder's manifest lists: in the run's own folder, the run itself."""
    target = run_copy if out == "the_run" else run_copy.parent
    refused(tmp_path, ["report", run_copy, "--out", target, "--force"], ("--out", "input folder"), keep=run_copy)


def test_a_named_pipe_as_an_output_folders_manifest_is_refused_not_waited_on(tmp_path):
    out = tmp_path / "o"
    out.mkdir()
    os.mkfifo(out / ".tornado-output.json")
    for force in ([], ["--force"]):
        refused(tmp_path, ["eval", "--scenario", "spl", "--episodes", "2", "--out", out, *force],
                (".tornado-output.json", "not a regular file"), absent=())  # fmt: skip


@pytest.mark.parametrize("how", ["fifo", "steps_inf", "steps_text", "steps_fraction", "reward_bool"])
def test_report_on_a_damaged_training_log(tmp_path, how):
    run = tmp_path / "train"
    run.mkdir()
    progress = run / "progress.csv"
    rows = {"steps_inf": "inf,,", "steps_text": "abc,,", "steps_fraction": "10.5,-3.0,40", "reward_bool": "100,True,40"}
    if how == "fifo":
        os.mkfifo(progress)
    else:
        progress.write_text(f"steps,mean_reward,mean_length\n{rows[how]}\n")
    refused(tmp_path, ["report", run, "--out", "o"], ("progress.csv",))


def test_report_given_the_same_run_twice(tmp_path, run_copy):
    refused(tmp_path, ["report", run_copy, run_copy, "--out", "o"], ("run",))


# --- policy files -------------------------------------------------------------------------------


def _policy(tmp: Path, how: str) -> Path:
    p = tmp / "p.safetensors"
    if how == "folder":
        p.mkdir()
    elif how == "empty":
        p.write_bytes(b"")
    elif how == "truncated":
        actor_file(p)
        p.write_bytes(p.read_bytes()[:-40])
    elif how == "huge_metadata":
        actor_file(p, {"card": json.dumps({"x": "y" * (50 << 20)})})
    elif how == "header_claims_huge":
        p.write_bytes((1 << 62).to_bytes(8, "little") + b"{}")
    elif how == "bool_weights":
        actor_file(p, tensors={"layer0.bias": np.zeros(8, np.bool_)})
    elif how == "int8_weights":
        actor_file(p, tensors={"layer0.weight": np.zeros((8, 15), np.int8)})
    elif how == "float16_inf":
        actor_file(p, tensors={"layer0.bias": np.full(8, np.inf, np.float16)})
    elif how == "text_file":
        p.write_text("this is not an actor\n")
    elif how == "pickle":
        import pickle

        p.write_bytes(pickle.dumps({"a": 1}))
    elif how == "torch_checkpoint":
        p.write_bytes(b"PK\x03\x04" + b"\x00" * 100)
    elif how == "missing":
        pass
    elif how == "fifo":  # opening it for reading would wait for a writer forever
        os.mkfifo(p)
    elif how == "scale_nan":
        actor_file(p, {"action_scale_m": "nan"})
    elif how == "scale_underscore":  # Python's float reads "0_1" as 1.0
        actor_file(p, {"action_scale_m": "0_1"})
    elif how == "policy_hz_zero":
        actor_file(p, {"policy_hz": "0"})
    elif how == "no_metadata":
        base = random_actor(hidden=(8,), seed=1)
        t = {}
        for k, (wt, b) in enumerate(base.weights):
            t[f"layer{k}.weight"], t[f"layer{k}.bias"] = np.ascontiguousarray(wt.T), b
        save_file(t, str(p))
    else:  # pragma: no cover
        raise AssertionError(how)
    return p


def test_a_float16_actor_loads_without_a_numpy_warning(tmp_path):
    from safetensors.numpy import load_file

    from tornadodrone.policy import MlpActor

    p = actor_file(tmp_path / "f16.safetensors")
    with safe_open(str(p), "numpy") as f:
        meta = f.metadata()
    save_file({k: v.astype(np.float16) for k, v in load_file(str(p)).items()}, str(p), metadata=meta)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # numpy's "overflow encountered in cast" comparing with the 1e6 bound
        actor = MlpActor.load(p)
    assert actor.weights[0][0].dtype == np.float32  # computed in float32, as every actor


POLICY_DAMAGE = ["folder", "empty", "truncated", "huge_metadata", "header_claims_huge", "bool_weights",
                 "int8_weights", "float16_inf", "text_file", "pickle", "torch_checkpoint", "missing", "fifo",
                 "scale_nan", "scale_underscore", "policy_hz_zero", "no_metadata"]  # fmt: skip


@pytest.mark.parametrize("how", POLICY_DAMAGE)
@pytest.mark.parametrize("command", ["eval", "fly"])
def test_bad_policy_file(tmp_path, command, how):
    p = _policy(tmp_path, how)
    args = ["eval", "--scenario", "spl", "--episodes", "1"] if command == "eval" else ["fly"]
    needles = {"folder": ("is a folder",), "missing": ("not found",), "fifo": ("not a regular file",)}.get(how, ())
    refused(tmp_path, [*args, "--policy", p, "--out", "o"], ("p.safetensors", *needles))


# --- train --resume -----------------------------------------------------------------------------


@pytest.mark.parametrize("what", ["missing", "a_file", "empty_folder", "eval_run", "garbage_checkpoint",
                                  "train_json_only"])  # fmt: skip
def test_resume_on_something_that_is_not_a_training_run(tmp_path, run_copy, what):
    target = tmp_path / "r"
    if what == "a_file":
        target.write_text("x")
    elif what == "empty_folder":
        target.mkdir()
    elif what == "eval_run":
        target = run_copy
    elif what == "garbage_checkpoint":
        (target / "checkpoint").mkdir(parents=True)
        for name in ("state.json", "weights.safetensors", "optim.safetensors", "replay.npz"):
            (target / "checkpoint" / name).write_bytes(os.urandom(64))
        (target / "train.json").write_text("{}")
    elif what == "train_json_only":
        target.mkdir()
        (target / "train.json").write_text('{"steps": 5}')
    refused(tmp_path, ["train", "--resume", target], (target.name,), keep=tmp_path)


def test_resume_with_a_different_out(tmp_path):
    (tmp_path / "r").mkdir()
    refused(tmp_path, ["train", "--resume", "r", "--out", "other"], ("--out",), absent=("other",))


# --- flight: URIs, fences, ports ----------------------------------------------------------------

BAD_URIS = {
    "port_text": "udp://127.0.0.1:notaport",
    "port_huge": "udp://127.0.0.1:99999",
    "port_zero": "udp://127.0.0.1:0",
    "port_negative": "udp://127.0.0.1:-5",
    "no_port": "udp://127.0.0.1",
    "empty": "''",
    "no_scheme": "127.0.0.1:19850",
    "unknown_scheme": "http://127.0.0.1:19850",
    "radio_garbage": "radio://zz/xx/yy",
    "radio_channel_huge": "radio://0/999/2M",
    "only_scheme": "udp://",
    "spaces": "'udp:// 127.0.0.1 :19850'",
    "ipv6_broken": "'udp://[::1:19850'",
    "newline": '"udp://127.0.0.1:19850\\nrm"',
}


def _flight_profile(tmp: Path, **flight: str) -> Path:
    base = (ROOT / "tornadodrone" / "profiles_data" / "flight" / "dry-run.yaml").read_text()
    for key, value in flight.items():
        lines = base.splitlines()
        idx = next(i for i, ln in enumerate(lines) if ln.strip().startswith(f"{key}:"))
        indent = lines[idx][: len(lines[idx]) - len(lines[idx].lstrip())]
        lines[idx] = f"{indent}{key}: {value}"
        base = "\n".join(lines) + "\n"
    path = tmp / "f.yaml"
    path.write_text(base)
    return path


@pytest.mark.parametrize("case", sorted(BAD_URIS))
def test_fly_with_a_malformed_uri(tmp_path, case):
    prof = _flight_profile(tmp_path, uri=BAD_URIS[case])
    line = refused(tmp_path, ["fly", "--profile", prof, "--out", "o"], ("uri",), absent=())
    assert "f.yaml" in line or "uri" in line.lower()


def test_fly_to_an_unknown_host_is_exit_3(tmp_path):
    prof = _flight_profile(tmp_path, uri="udp://no-such-host.invalid:19850")
    refused(tmp_path, ["fly", "--profile", prof, "--out", "o"], ("no-such-host",), code=3, absent=())
    assert (tmp_path / "o" / "run.json").is_file()  # the flight log is written: the flight had started


@pytest.mark.parametrize("flight, needle", [
    ({"arena_min_m": "[2.5, -2.5, -0.1]", "arena_max_m": "[-2.5, 2.5, 2.5]"}, "arena"),
    ({"arena_max_m": "[2.5, 2.5, 1.0]"}, "start_height_m"),
    ({"arena_max_m": "[.nan, 2.5, 2.5]"}, "arena_max_m"),
    ({"start_height_m": "-1"}, "start_height_m"),
    ({"start_height_m": ".inf"}, "start_height_m"),
    ({"setpoint_hz": "0"}, "setpoint_hz"),
    ({"setpoint_hz": "1e9"}, "setpoint_hz"),
    ({"takeoff_s": "-2"}, "takeoff_s"),
    ({"connect_timeout_s": "0"}, "connect_timeout_s"),
    ({"connect_timeout_s": ".nan"}, "connect_timeout_s"),
    ({"tilt_limit_deg": "720"}, "tilt_limit_deg"),
    ({"max_flight_s": "-1"}, "max_flight_s"),
    ({"battery_critical_v": "9"}, "battery"),
    ({"battery_critical_v": "3.9"}, "must be at most battery_warn_v"),  # a warning that could never come first
    ({"touchdown_height_m": "0.5"}, "touchdown_height_m"),  # "touchdown" would stop the motors 0.5 m up
    ({"mocap_stale_s": "0.005"}, "frame period"),  # 100 Hz mocap: stale between any two frames
    ({"mocap": "{type: sim, noise_m: 0.001, rate_hz: 0}"}, "rate_hz"),
    ({"mocap": "{type: laser}"}, "mocap.type"),
    ({"mocap": "{type: sim, drone_body: cf, pad_body: cf}"}, "both name 'cf'"),  # the drone would chase itself
    ({"scenario": "no-such-scenario"}, "no-such-scenario"),
    ({"scenario": "all"}, "scenario"),
    ({"scenario": "''"}, "scenario"),
    ({"seed": "-3"}, "seed"),
    ({"drone_start_m": "[.nan, 0]"}, "drone_start_m"),
    ({"policy": "nope.safetensors"}, "nope.safetensors"),
    ({"policy": "''"}, "policy"),
])  # fmt: skip
def test_fly_with_a_bad_flight_profile(tmp_path, flight, needle):
    prof = _flight_profile(tmp_path, **flight)
    refused(tmp_path, ["fly", "--profile", prof, "--out", "o"], (needle,), absent=())


def test_fly_from_outside_the_fence_is_exit_7_with_a_log(tmp_path):
    prof = _flight_profile(tmp_path, drone_start_m="[99, 0]")
    refused(tmp_path, ["fly", "--profile", prof, "--out", "o"], ("geofence", "not armed"), code=7, absent=())
    assert (tmp_path / "o" / "run.json").is_file()


@pytest.fixture
def busy_udp_port():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    yield s.getsockname()[1]
    s.close()


def test_emulate_on_a_port_in_use(tmp_path, busy_udp_port):
    refused(tmp_path, ["emulate", "--port", busy_udp_port], (str(busy_udp_port), "in use"), code=2)


def test_dry_run_on_a_port_in_use_is_exit_3(tmp_path, busy_udp_port):
    prof = _flight_profile(tmp_path, uri=f"udp://127.0.0.1:{busy_udp_port}")
    refused(tmp_path, ["fly", "--profile", prof, "--out", "o"], ("in use",), code=3, absent=())


@pytest.mark.parametrize("args, needles", [
    (["--pad", "vicon", "--seed", "3"], ("vicon", "--seed", "real crazyflie")),  # a real flight has no world
    (["--scenario", "nope"], ("nope", "no such scenario")),
    (["--scenario", "all"], ("one scenario",)),
    (["--seed", "-1"], ("--seed",)),
])  # fmt: skip
def test_fly_scenario_and_seed_are_for_a_dry_run_world(tmp_path, args, needles):
    refused(tmp_path, ["fly", *args, "--out", "o"], needles)


def test_fly_into_an_existing_run_folder_leaves_it_untouched(tmp_path, run_copy):
    refused(tmp_path, ["fly", "--out", run_copy], ("already holds",), keep=run_copy, absent=())


def test_fly_pad_vicon_without_a_vicon_is_exit_6_with_a_log(tmp_path):
    """`tornado fly --pad vicon` is a real flight (profile vicon); no server answers: one line, exit 6, log kept."""
    line = refused(tmp_path, ["fly", "--pad", "vicon", "--out", "o"], ("vicon://", "no vicon server"), code=6,
                   absent=())  # fmt: skip
    assert "flight log: o" in line and json.loads((tmp_path / "o" / "run.json").read_text())["exit_code"] == 6


def test_fly_with_an_empty_out_leaves_the_run_in_the_current_folder_untouched(tmp_path, run_copy):
    """``--out ''`` (an unset shell variable) is refused, not read as the current folder."""
    refused(run_copy, ["fly", "--out", ""], ("--out", "empty"), keep=run_copy, absent=())


def test_fly_log_cannot_overwrite_the_run_in_the_current_folder(tmp_path, run_copy):
    refused(run_copy, ["fly", "--out", "."], ("already holds",), keep=run_copy, absent=())


def test_emulate_on_port_0_listens_on_a_free_port_and_sigterm_is_exit_0(tmp_path):
    """Port 0 is documented as "any free port": the ready line names the real one; SIGTERM stops it, exit 0."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen([sys.executable, "-m", "tornadodrone.cli", "emulate", "--port", "0"], cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)  # fmt: skip
    try:
        line = proc.stdout.readline()  # blocks until the ready line (or EOF if it died)
        assert line.startswith("ready: udp://127.0.0.1:"), line + proc.stderr.read()
        assert int(line.split()[1].rsplit(":", 1)[1]) > 0
        proc.terminate()
        out, err = proc.communicate(timeout=30)
    finally:
        proc.kill()
    assert proc.returncode == 0 and "Traceback" not in out + err, (proc.returncode, err)


@pytest.mark.parametrize("sig", ["SIGTERM", "SIGINT", "SIGHUP"])
def test_a_signalled_baseline_keeps_the_scenarios_that_finished_as_a_run(tmp_path, sig):
    """SIGTERM and a hang-up (the ssh session gone) end a command as Ctrl-C does: one line, exit 130, and what
    finished is a run a report reads."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    args = ["baseline", "--scenario", "table", "--episodes", "100", "--seed", "1", "--out", "bl"]
    code, rest, errors = signal_on_line(args, tmp_path, lambda line: line.startswith("LMPL:"),  # SPL's folder written
                                        getattr(signal, sig), env)  # fmt: skip
    assert code == 130 and "Traceback" not in rest, (code, rest[-2000:])
    assert len(errors) == 1 and "bl holds the" in errors[0] and "not run: " in errors[0], errors
    assert "CHASE-WD-8500" in errors[0]
    meta = json.loads((tmp_path / "bl" / "run.json").read_text())
    assert meta["scenarios"][0] == "SPL" and "CHASE-WD-8500" in meta["interrupted"]["scenarios_not_run"]
    rc, out, err = run_cli(["report", "bl", "--out", "rep"], tmp_path, timeout_s=300)
    assert rc == 0, err
    assert "; interrupted, not run: " in (tmp_path / "rep" / "report.md").read_text()


def test_a_second_signal_while_the_first_winds_down_changes_nothing(tmp_path):
    """One signal ends the command; a second one, sent at once, is ignored: exit 130 (not 143), one line, and
    the finished scenarios still a run."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    args = ["baseline", "--scenario", "table", "--episodes", "100", "--seed", "1", "--out", "bl"]
    proc = subprocess.Popen([sys.executable, "-m", "tornadodrone.cli", *args], cwd=tmp_path, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, env=env, preexec_fn=default_sigint)  # fmt: skip
    try:
        for line in proc.stdout:
            if line.startswith("LMPL:"):  # SPL's folder written
                break
        proc.send_signal(signal.SIGTERM)
        proc.send_signal(signal.SIGTERM)
        proc.send_signal(signal.SIGINT)
        rest = proc.stdout.read()
        proc.wait(timeout=120)
    finally:
        proc.kill()
    errors = [ln for ln in rest.splitlines() if ln.startswith("error:")]
    assert proc.returncode == 130 and "Traceback" not in rest, (proc.returncode, rest[-2000:])
    assert len(errors) == 1 and "bl holds the" in errors[0], errors
    meta = json.loads((tmp_path / "bl" / "run.json").read_text())
    assert meta["scenarios"][0] == "SPL"
    folders = {p.name for p in (tmp_path / "bl").iterdir() if p.is_dir()}
    assert folders == {s.lower() for s in meta["scenarios"]}  # no half-written scenario folder beside them


def test_a_scenario_whose_writing_fails_leaves_no_half_written_folder(tmp_path, monkeypatch):
    from tornadodrone import runfolder

    run = _one_run(tmp_path)
    sc = runfolder.read_run(run).scenarios["SPL"]
    traces = sc.traces()

    def full_disk(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(runfolder.np, "savez_compressed", full_disk)
    with pytest.raises(OSError):
        runfolder.write_scenario(tmp_path / "new" / "spl", load_profile_of(sc), sc.episodes, traces, sc.summary)
    assert not (tmp_path / "new" / "spl").exists()


def load_profile_of(sc):
    from tornadodrone.profiles import load_profile

    return load_profile(sc.folder / "profile.yaml")


# --- run files that are not what they claim ------------------------------------------------------
def _one_run(tmp_path):
    from tornadodrone.ekf import EkfPidBaseline
    from tornadodrone.evaluation.suite import run_suite
    from tornadodrone.profiles import load_profile, resolve_scenarios

    prof = load_profile(resolve_scenarios("spl")[0])
    run_suite([prof], lambda p: (lambda n, dt: EkfPidBaseline(n, dt, p.baseline)), "baseline", tmp_path / "run", 2, 1)
    return tmp_path / "run"


@pytest.mark.slow
def test_a_named_pipe_a_deep_json_and_a_lying_npz_are_one_line_each(tmp_path):
    import json as _json
    import os

    import numpy as np

    from tornadodrone.runfolder import RunFolderError, read_run

    run = _one_run(tmp_path)
    summary = run / "spl" / "summary.json"
    summary.unlink()
    os.mkfifo(summary)  # a reader that opened it would wait forever
    with pytest.raises(RunFolderError, match="not a regular file"):
        read_run(run)
    summary.unlink()
    summary.write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(RunFolderError, match="nested too deeply|not valid JSON"):
        read_run(run)
    summary.write_text(_json.dumps({"episodes": 2}))
    import io
    import zipfile

    traces = run / "spl" / "traces.npz"
    member = io.BytesIO()  # a 12-byte array whose header claims 12 GB, in a zip with a correct CRC
    np.lib.format.write_array_header_1_0(member, {"descr": "<f4", "fortran_order": False,
                                                  "shape": (1_000_000_000, 1, 3)})  # fmt: skip
    member.write(np.zeros(3, np.float32).tobytes())
    with zipfile.ZipFile(traces, "a") as z:
        z.writestr("huge.npy", member.getvalue())
    sc = read_run(run).scenarios["SPL"]
    with pytest.raises(RunFolderError, match="claims"):
        sc.traces()


def test_check_refuses_to_overwrite_its_own_input(tmp_path):
    from typer.testing import CliRunner

    from tornadodrone.cli import app

    mine = tmp_path / "mine.yaml"
    mine.write_text("# my notes\nname: mine\n")
    os.link(mine, tmp_path / "hard.yaml")  # the same file under another name
    (tmp_path / "soft.yaml").symlink_to(mine)
    for target in (mine, tmp_path / "hard.yaml", tmp_path / "soft.yaml"):
        r = CliRunner().invoke(app, ["check", str(mine), "--resolved", str(target)])
        assert r.exit_code == 2 and "is the profile being checked" in r.stderr
        assert mine.read_text() == "# my notes\nname: mine\n"


def _stdout_closed() -> None:
    os.close(1)  # in the child before it starts: `tornado ... >&-`


def test_a_stdout_closed_from_the_start_is_exit_74_after_the_work(tmp_path):
    """`tornado eval ... >&-`: the run is written, and the table that reaches no one is an error, not silence."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    res = subprocess.run([sys.executable, "-m", "tornadodrone.cli", "-q", "eval", "--scenario", "spl", "--episodes",
                          "2", "--out", "ev"], cwd=tmp_path, env=env, stdout=None, stderr=subprocess.PIPE, text=True,
                         preexec_fn=_stdout_closed, timeout=300, check=False)  # fmt: skip
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert res.returncode == 74 and lines == ["error: stdout: closed, so what the command prints reaches no one"], (
        res.stderr[-2000:])
    assert (tmp_path / "ev" / "run.json").is_file() and (tmp_path / "ev" / "spl" / "episodes.csv").is_file()


def test_the_emulator_serves_with_its_stdout_closed(tmp_path):
    """`tornado emulate >&-` (a launcher that keeps no output): it serves, and SIGTERM stops it, exit 0."""
    from tornadodrone.link import crtp
    from tornadodrone.link.dryrun import free_port

    port = free_port()
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen([sys.executable, "-m", "tornadodrone.cli", "emulate", "--port", str(port)], cwd=tmp_path,
                            env=env, stderr=subprocess.PIPE, text=True, preexec_fn=_stdout_closed)  # fmt: skip
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.settimeout(1.0)
    try:
        for _ in range(120):  # no ready line to read: ask the link until it answers (a socket event, not a sleep)
            sock.sendto(crtp.encode(crtp.LINKCTRL, crtp.LINK_ECHO, b"anyone?"), ("127.0.0.1", port))
            try:
                if sock.recv(64).endswith(b"anyone?"):
                    break
            except (TimeoutError, ConnectionRefusedError):
                continue
        else:
            pytest.fail("the emulator never answered")
        proc.terminate()
        _, err = proc.communicate(timeout=30)
    finally:
        sock.close()
        proc.kill()
    assert proc.returncode == 0 and "Traceback" not in err, err[-2000:]
