"""Training run folders: never mixed, resumed exactly from the checkpoint, corrupt files named."""

from __future__ import annotations

import csv
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from tornadodrone.cli import app
from tornadodrone.errors import BadInputError
from tornadodrone.policy import MlpActor
from tornadodrone.policy.checkpoint import CheckpointError
from tornadodrone.policy.train import train
from tornadodrone.profiles import parse_profile

pytestmark = pytest.mark.xdist_group("tiny-run")  # one worker trains the tiny run, once

# Small enough to train in seconds: 256 steps, an evaluation every 128 steps (2 episodes of 2 s).
TINY = {
    "name": "tiny-run", "seed": 3, "env": {"episode_s": 2.0},
    "train": {"steps": 256, "n_envs": 8, "net_arch": [16], "batch_size": 16, "learning_starts": 64,
              "buffer_size": 2000, "gradient_steps": 1, "eval_every_steps": 128, "eval_episodes": 2,
              "eval_scenarios": ["spl"], "checkpoint_every_s": 1000, "final_eval_episodes": 0},
}  # fmt: skip


@pytest.fixture(scope="module")
def trained(tmp_path_factory) -> Path:
    """A finished tiny run (checkpoint at step 256); tests work on copies of it."""
    folder = tmp_path_factory.mktemp("tiny") / "run"
    train(parse_profile(TINY), folder)
    return folder


@pytest.fixture
def run(trained, tmp_path) -> Path:
    copy = tmp_path / "run"
    shutil.copytree(trained, copy)
    return copy


@pytest.fixture
def profile_file(tmp_path) -> Path:
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump(TINY))
    return path


def error_line(result) -> str:
    lines = [ln for ln in result.stderr.splitlines() if ln.strip()]
    assert result.exit_code == 2, (result.exit_code, result.output)
    assert len(lines) == 1 and "Traceback" not in result.output, result.output
    return lines[0]


def invoke(*args) -> object:
    return CliRunner().invoke(app, [str(a) for a in args])


def steps_column(path: Path) -> list[int]:
    with path.open(newline="") as f:
        return [int(r[0]) for r in list(csv.reader(f))[1:]]


def test_train_out_onto_an_existing_run_is_refused_and_keeps_its_best_actor(run, profile_file):
    best = (run / "best.safetensors").read_bytes()
    progress = (run / "progress.csv").read_text()
    line = error_line(invoke("train", "--profile", profile_file, "--out", run, "--steps", "128"))
    assert "--resume" in line and str(run) in line
    assert (run / "best.safetensors").read_bytes() == best and (run / "progress.csv").read_text() == progress


def test_train_out_onto_a_file_is_refused(tmp_path, profile_file):
    (tmp_path / "afile").write_text("")
    assert "not a folder" in error_line(invoke("train", "--profile", profile_file, "--out", tmp_path / "afile"))


def test_resume_refuses_a_different_seed(run):
    line = error_line(invoke("train", "--resume", run, "--seed", "4"))
    assert "--seed 4" in line and "seed 3" in line


def test_resume_refuses_a_different_profile_naming_the_field(run, tmp_path):
    other = tmp_path / "other.yaml"
    other.write_text(yaml.safe_dump({**TINY, "train": {**TINY["train"], "batch_size": 32}}))
    assert "train.batch_size" in error_line(invoke("train", "--resume", run, "--profile", other))


def test_resume_refuses_out_elsewhere(run, tmp_path):
    assert "--resume" in error_line(invoke("train", "--resume", run, "--out", tmp_path / "elsewhere"))


def test_resume_with_the_same_profile_and_seed_continues(run, profile_file):
    res = invoke("train", "--resume", run, "--profile", profile_file, "--seed", "3", "--steps", "384")
    assert res.exit_code == 0, res.output
    assert json.loads((run / "train.json").read_text())["steps"] == 384


def _fake_future(run: Path) -> None:
    """What a run killed after its checkpoint leaves: rows, an actor and a best actor past step 256."""
    with (run / "progress.csv").open("a", newline="") as f:
        csv.writer(f).writerows([[300, 9.9, 1, 0, 0, 0, 0], [340, 9.9, 1, 0, 0, 0, 0]])
        f.write("35")  # a row cut by kill -9
    with (run / "evals.csv").open("a", newline="") as f:
        csv.writer(f).writerow([320, 9.9, 1.0, 1.0, 1.0])
    shutil.copy(run / "final.safetensors", run / "actors" / "step_00000320.safetensors")
    shutil.copy(run / "final.safetensors", run / "best.safetensors")


def test_resume_truncates_logs_and_actors_to_the_checkpoint(run):
    _fake_future(run)
    res = invoke("train", "--resume", run, "--steps", "384")
    assert res.exit_code == 0, res.output
    for name in ("progress.csv", "evals.csv"):
        steps = steps_column(run / name)
        assert steps == sorted(set(steps)), (name, steps)  # never backwards, never twice
        assert 320 not in steps and 300 not in steps
    assert steps_column(run / "evals.csv") == [128, 256, 384]
    assert not (run / "actors" / "step_00000320.safetensors").exists()
    # The best actor the checkpoint knew (step 128: all evaluations tie at 0 %) is back.
    assert MlpActor.load(run / "best.safetensors").card["steps"] == 128


def test_resume_from_checkpoint_old_when_only_it_is_intact(run):
    (run / "checkpoint").rename(run / "checkpoint.old")  # killed between the two renames
    res = invoke("train", "--resume", run, "--steps", "384")
    assert res.exit_code == 0, res.output
    assert json.loads((run / "train.json").read_text())["steps"] == 384


def test_resume_from_checkpoint_old_when_the_current_one_is_corrupt(run):
    shutil.copytree(run / "checkpoint", run / "checkpoint.old")
    (run / "checkpoint" / "state.json").write_text("{not json")
    res = invoke("train", "--resume", run, "--steps", "384")
    assert res.exit_code == 0, res.output


def _edit_state(path: Path, **changes) -> None:
    path.write_text(json.dumps({**json.loads(path.read_text()), **changes}))


def _drop_optimizer_metadata(path: Path, key: str) -> None:
    from safetensors import safe_open
    from safetensors.torch import save_file

    with safe_open(str(path), "pt") as f:
        meta, tensors = f.metadata(), {k: f.get_tensor(k) for k in f.keys()}  # noqa: SIM118
    save_file(tensors, str(path), metadata={k: v for k, v in meta.items() if k != key})


def _edit_replay(path: Path, **changes) -> None:
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files}
    np.savez(path.with_suffix(""), **{**arrays, **changes})  # savez appends .npz


@pytest.mark.parametrize(
    "name, damage",
    [
        ("weights.safetensors", lambda p: p.write_bytes(p.read_bytes()[: len(p.read_bytes()) // 2])),
        ("optim.safetensors", lambda p: p.write_bytes(b"garbage")),
        ("optim.safetensors", lambda p: _drop_optimizer_metadata(p, "critic.param_groups")),
        ("replay.npz", lambda p: p.write_bytes(p.read_bytes()[:100])),
        ("state.json", lambda p: p.write_text('{"num_timesteps": -1}')),
        ("state.json", lambda p: p.unlink()),
        ("state.json", lambda p: _edit_state(p, wall_s="long")),
        ("state.json", lambda p: _edit_state(p, num_timesteps=True)),
        ("state.json", lambda p: _edit_state(p, last_eval_step="many")),
        ("replay.npz", lambda p: _edit_replay(p, pos=np.int64(10**9))),
        ("replay.npz", lambda p: _edit_replay(p, pos=np.float64(3.5))),
    ],
)
def test_corrupt_checkpoint_is_one_line_naming_the_file(run, name, damage):
    damage(run / "checkpoint" / name)
    line = error_line(invoke("train", "--resume", run, "--steps", "384"))
    assert str(run / "checkpoint" / name) in line


def _nan_weight(path: Path) -> None:
    from safetensors.torch import load_file, save_file

    weights = load_file(str(path))
    first = next(k for k, v in weights.items() if v.is_floating_point())
    weights[first].view(-1)[0] = float("nan")
    save_file(weights, str(path))


@pytest.mark.parametrize("damage", ["nan-observation", "complex-rewards", "nan-weight"])
def test_a_checkpoint_holding_nan_is_refused_and_the_trained_actors_stay(run, damage):
    """One NaN transition turns every weight NaN within a few updates: resuming from it would overwrite
    the run's good actors with ones that cannot fly."""
    ckpt = run / "checkpoint"
    with np.load(ckpt / "replay.npz") as data:
        obs, rewards = data["observations"].copy(), data["rewards"]
    if damage == "nan-observation":
        obs[0] = np.nan
        _edit_replay(ckpt / "replay.npz", observations=obs)
    elif damage == "complex-rewards":
        _edit_replay(ckpt / "replay.npz", rewards=rewards.astype(complex))
    else:
        _nan_weight(ckpt / "weights.safetensors")
    before = {p.name: p.read_bytes() for p in run.glob("*.safetensors")}
    name = "weights.safetensors" if damage == "nan-weight" else "replay.npz"
    line = error_line(invoke("train", "--resume", run, "--steps", "384"))
    assert str(ckpt / name) in line and ("NaN" in line or "not numbers" in line)
    assert {p.name: p.read_bytes() for p in run.glob("*.safetensors")} == before


def test_an_actor_with_nan_weights_is_never_written(tmp_path):
    from tornadodrone.policy import PolicyError
    from tornadodrone.policy.actor import random_actor

    actor = random_actor(hidden=(8,), seed=1)
    actor.weights[0][0][0, 0] = np.nan
    with pytest.raises(PolicyError, match="NaN or inf"):
        actor.save(tmp_path / "a.safetensors")
    assert not (tmp_path / "a.safetensors").exists()


def test_a_checkpoint_with_a_pickled_optimizer_is_refused_not_unpickled(run):
    ckpt = run / "checkpoint"
    (ckpt / "optim.safetensors").unlink()
    (ckpt / "optim.pt").write_bytes(b"\x80\x04K*.")  # a pickle: never read
    line = error_line(invoke("train", "--resume", run, "--steps", "384"))
    assert str(ckpt) in line and "optim.pt" in line and "train the run again" in line


def test_resume_without_profile_yaml_is_one_line(run):
    (run / "profile.yaml").unlink()
    assert "profile.yaml" in error_line(invoke("train", "--resume", run))


def test_train_function_refuses_bad_counts(tmp_path):
    for kwargs in ({"steps": 0}, {"steps": -5}, {"seed": -1}):
        with pytest.raises(BadInputError):
            train(parse_profile(TINY), tmp_path / "x", **kwargs)
        assert not (tmp_path / "x").exists()
    with pytest.raises(CheckpointError, match="no checkpoint"):
        train(None, tmp_path, resume=True)


def test_a_network_too_big_for_this_machine_is_refused_before_any_folder(tmp_path):
    from tornadodrone.evaluation.runner import machine_memory_bytes
    from tornadodrone.policy.train import train_memory_bytes

    big = parse_profile({**TINY, "train": {**TINY["train"], "n_envs": 4096, "net_arch": [4096] * 16}})
    assert train_memory_bytes(big) > machine_memory_bytes() / 2
    with pytest.raises(BadInputError, match=r"net_arch \[4096, .*GiB"):
        train(big, tmp_path / "run")
    assert not (tmp_path / "run").exists()
    small = parse_profile(TINY)
    assert train_memory_bytes(small) < 50 * 2**20  # the tiny run: a few MiB


def test_a_checkpoint_gives_back_the_optimizers_exactly_without_pickle(tmp_path):
    import torch
    from stable_baselines3 import TD3

    from tornadodrone.policy.checkpoint import load_checkpoint, save_checkpoint

    model = TD3("MlpPolicy", "Pendulum-v1", learning_starts=16, train_freq=4, seed=0, policy_kwargs={"net_arch": [8]})
    model.learn(64)
    save_checkpoint(model, tmp_path / "checkpoint", {"wall_s": 1.0})
    assert sorted(p.name for p in (tmp_path / "checkpoint").iterdir()) == [
        "optim.safetensors", "replay.npz", "state.json", "weights.safetensors"]  # fmt: skip
    fresh = TD3("MlpPolicy", "Pendulum-v1", learning_starts=16, train_freq=4, seed=1, policy_kwargs={"net_arch": [8]})
    load_checkpoint(fresh, tmp_path / "checkpoint")
    for name in ("actor", "critic"):
        saved, back = getattr(model, name).optimizer.state_dict(), getattr(fresh, name).optimizer.state_dict()
        assert back["state"].keys() == saved["state"].keys() and len(saved["state"]) > 0
        for index, entry in saved["state"].items():
            for field, value in entry.items():
                assert torch.equal(back["state"][index][field], value), (name, index, field)
        assert json.loads(json.dumps(back["param_groups"])) == json.loads(json.dumps(saved["param_groups"]))


def test_report_refuses_a_bad_training_profile_before_writing_anything(run, tmp_path):
    text = (run / "profile.yaml").read_text()
    (run / "profile.yaml").write_text(text.replace("env:\n", "env:\n  bogus_field: 1\n", 1))
    line = error_line(invoke("report", run, "--out", tmp_path / "rep"))
    assert str(run / "profile.yaml") in line and "bogus_field" in line
    assert not (tmp_path / "rep").exists()


def test_a_full_disk_while_saving_an_actor_names_the_file_and_keeps_the_old_one(tmp_path, monkeypatch):
    """safetensors raises its own error, naming no file, when a write fails (No space left on device)."""
    import safetensors

    from tornadodrone.policy import BUNDLED_POLICY, MlpActor
    from tornadodrone.policy import actor as actor_module

    good = tmp_path / "agent.safetensors"
    good.write_bytes(BUNDLED_POLICY.read_bytes())
    actor = MlpActor.load(good)

    def full_disk(tensors, path, metadata=None):
        Path(path).write_bytes(b"cut")  # a part written, then the disk is full
        raise safetensors.SafetensorError("Error while serializing: I/O error: No space left on device (os error 28)")

    monkeypatch.setattr(actor_module, "save_file", full_disk)
    with pytest.raises(OSError) as exc:
        actor.save(good)
    assert exc.value.errno == 28 and exc.value.filename == str(good)
    assert good.read_bytes() == BUNDLED_POLICY.read_bytes() and [p.name for p in tmp_path.iterdir()] == [good.name]
