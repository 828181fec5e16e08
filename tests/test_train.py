"""Training: a short run beats random on a tiny task; kill-and-resume continues; exports are pickle-free."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from signalled import signal_on_line

from tornadodrone.env.vec_env import TornadoVecEnv
from tornadodrone.policy import MlpActor
from tornadodrone.policy.actor import random_actor
from tornadodrone.policy.train import train
from tornadodrone.profiles import parse_profile

TINY = {
    "name": "tiny",
    "seed": 3,
    "env": {
        "episode_s": 3.0,
        "action_scale_m": 0.25,
        "start": {"height_above_pad_m": [0.3, 0.4], "radius_m": [0.0, 0.15]},
    },
    "train": {
        "steps": 6000, "n_envs": 16, "net_arch": [64, 64], "batch_size": 64, "learning_starts": 800,
        "gradient_steps": 2, "eval_every_steps": 100000, "eval_episodes": 8, "eval_scenarios": ["spl"],
        "checkpoint_every_s": 1000, "action_noise": 0.2, "final_eval_episodes": 0,
    },
}  # fmt: skip


def mean_return(actor: MlpActor, profile, episodes: int = 32) -> float:
    env = TornadoVecEnv(profile.env, episodes, seed=123)
    obs = env.reset()
    total, done_once = np.zeros(episodes), np.zeros(episodes, bool)
    for _ in range(profile.env.max_policy_steps + 1):
        obs, r, dones, _ = env.step(actor.act(obs))
        total += np.where(done_once, 0.0, r)
        done_once |= dones
    return float(total.mean())


@pytest.mark.slow
def test_short_training_beats_random_on_a_tiny_task(tmp_path):
    prof = parse_profile(TINY)
    result = train(prof, tmp_path, steps=6000)
    trained = MlpActor.load(tmp_path / "final.safetensors")
    random_scores = [mean_return(random_actor(seed=s), prof) for s in range(3)]
    assert mean_return(trained, prof) > max(random_scores) + 5.0
    assert result.steps >= 6000
    card = trained.card
    assert card["steps"] == result.steps and card["seed"] == 3
    for name in ("profile.yaml", "progress.csv", "evals.csv", "train.json", "checkpoint/weights.safetensors"):
        assert (tmp_path / name).exists(), name


@pytest.mark.slow
def test_killed_run_resumes_where_it_stopped(tmp_path):
    prof = dict(TINY, train={**TINY["train"], "checkpoint_every_s": 2.0, "steps": 200000})
    path = tmp_path / "p.yaml"
    import yaml

    path.write_text(yaml.safe_dump(prof))
    run = tmp_path / "run"
    cmd = [sys.executable, "-m", "tornadodrone.cli", "train"]
    proc = subprocess.Popen([*cmd, "--profile", str(path), "--out", str(run)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    state_file = run / "checkpoint" / "state.json"
    deadline = time.time() + 120
    def saved_steps() -> int:
        return json.loads(state_file.read_text())["num_timesteps"] if state_file.exists() else 0

    while time.time() < deadline and saved_steps() <= 1500:
        time.sleep(0.5)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    killed_at = saved_steps()
    assert killed_at > 1500
    assert not (run / "final.safetensors").exists()
    target = killed_at + 1000
    done = subprocess.run([*cmd, "--resume", str(run), "--steps", str(target)],
                          capture_output=True, text=True, timeout=300)  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    final = json.loads((run / "train.json").read_text())
    assert target <= final["steps"] < target + 100  # continued the count, did not restart from zero
    assert final["wall_s"] > 0
    with np.load(run / "checkpoint" / "replay.npz") as buf:
        assert len(buf["rewards"]) * 16 >= final["steps"] - 16  # the replay buffer came back too


def test_resume_without_checkpoint_is_one_line_error(tmp_path):
    from typer.testing import CliRunner

    from tornadodrone.cli import app

    res = CliRunner().invoke(app, ["train", "--resume", str(tmp_path)])
    assert res.exit_code == 2 and "no checkpoint" in res.output


def test_a_stdout_that_fails_during_training_stops_the_output_not_the_run(tmp_path, monkeypatch):
    """`tornado train | head -1`: the run is trained, evaluated and carded; then it says stdout failed (74)."""
    import yaml
    from typer.testing import CliRunner

    from tornadodrone import cli

    prof = tmp_path / "tiny.yaml"
    prof.write_text(yaml.safe_dump({**TINY, "train": {**TINY["train"], "final_eval_episodes": 1}}))

    def gone(*args, **kwargs):
        raise BrokenPipeError(32, "Broken pipe")

    monkeypatch.setattr(cli.console, "print", gone)
    args = ["train", "--profile", str(prof), "--steps", "1000", "--out", str(tmp_path / "r")]
    res = CliRunner().invoke(cli.app, args)
    assert res.exit_code == 74 and "Broken pipe" in res.output, res.output
    for name in ("agent.safetensors", "MODEL_CARD.md", "results.csv", "evaluation"):
        assert (tmp_path / "r" / name).exists(), name


def test_exported_file_loads_without_pickle(tmp_path):
    path = tmp_path / "a.safetensors"
    random_actor().save(path)
    assert b"\x80\x04" not in path.read_bytes()[:64]  # no pickle protocol header
    assert Path(path).stat().st_size < 100_000


def _tb_scalars(folder: Path) -> dict[str, list[int]]:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    steps: dict[str, list[int]] = {}
    for event_file in sorted(folder.glob("**/events.out.tfevents.*")):
        acc = EventAccumulator(str(event_file), size_guidance={"scalars": 0})
        acc.Reload()
        for tag in acc.Tags()["scalars"]:
            steps.setdefault(tag, []).extend(e.step for e in acc.Scalars(tag))
    return steps


def test_short_run_writes_sb3_tags_once_per_step_and_the_last_evaluation(tmp_path):
    tiny = dict(TINY, train={**TINY["train"], "eval_every_steps": 800, "eval_episodes": 4, "learning_starts": 300})
    result = train(parse_profile(tiny), tmp_path, steps=1600)
    scalars = _tb_scalars(tmp_path / "tb")
    for tag in ("rollout/ep_rew_mean", "rollout/ep_len_mean", "rollout/success_rate", "eval/success_mean",
                "eval/success_SPL", "time/fps", "train/critic_loss"):  # fmt: skip
        assert scalars.get(tag), f"{tag} missing from TensorBoard (have {sorted(scalars)})"
    for tag, steps in scalars.items():
        assert len(steps) == len(set(steps)), f"{tag} logged more than once at a step: {steps}"
    assert max(scalars["eval/success_mean"]) == result.steps  # the final evaluation reached TensorBoard
    assert len(scalars["eval/success_mean"]) >= 2


@pytest.mark.slow
def test_sigterm_checkpoints_where_training_stopped_and_resume_goes_on(tmp_path):
    """SIGTERM (a scheduler's stop, or Ctrl-C) checkpoints the step it came at, not only every checkpoint_every_s."""
    import yaml

    path = tmp_path / "p.yaml"
    path.write_text(yaml.safe_dump(dict(TINY, train={**TINY["train"], "steps": 200000})))  # no periodic checkpoint
    run = tmp_path / "run"
    code, rest, errors = signal_on_line(["train", "--profile", str(path), "--out", str(run)], tmp_path,
                                        lambda line: line.startswith("training:") and "learning" in line,  # in learn()
                                        signal.SIGTERM)  # fmt: skip
    assert code == 130 and "Traceback" not in rest, (code, rest[-2000:])
    assert len(errors) == 1 and f"tornado train --resume {run}" in errors[0], errors
    stopped_at = json.loads((run / "checkpoint" / "state.json").read_text())["num_timesteps"]
    assert stopped_at > TINY["train"]["learning_starts"] and not (run / "final.safetensors").exists()
    cmd = [sys.executable, "-m", "tornadodrone.cli", "train"]
    done = subprocess.run([*cmd, "--resume", str(run), "--steps", str(stopped_at + 500)], capture_output=True,
                          text=True, timeout=300)  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    assert json.loads((run / "train.json").read_text())["steps"] >= stopped_at + 500


def test_a_curriculum_moves_the_start_from_its_ranges_to_env_start():
    from tornadodrone.policy.train import curriculum_start

    prof = parse_profile({**TINY, "train": {**TINY["train"], "curriculum": {
        "height_above_pad_m": [0.1, 0.2], "radius_m": [0.0, 0.05], "full_at": 0.5}}})  # fmt: skip
    first, half, full = (curriculum_start(prof, s, 6000) for s in (0, 1500, 3000))
    assert (first.height_above_pad_m, first.radius_m) == ((0.1, 0.2), (0.0, 0.05))
    assert half.height_above_pad_m == pytest.approx((0.2, 0.3)) and half.radius_m == pytest.approx((0.0, 0.1))
    assert full == prof.env.start == curriculum_start(prof, 6000, 6000)  # from full_at * steps on: env.start
    assert curriculum_start(prof, 3000, 12000).height_above_pad_m == pytest.approx((0.2, 0.3))  # train --steps
    assert curriculum_start(parse_profile(TINY), 0, 6000) == parse_profile(TINY).env.start  # no curriculum


def test_set_start_moves_where_the_next_episodes_start():
    from tornadodrone.profiles import StartConfig

    prof = parse_profile(TINY)
    env = TornadoVecEnv(prof.env, 64, seed=5)
    env.set_start(StartConfig(height_above_pad_m=(0.1, 0.12), radius_m=(0.0, 0.02)))
    env.reset()
    w = env.world
    rel = w.pos - w.pad.pos
    assert np.all((rel[:, 2] >= 0.1) & (rel[:, 2] <= 0.12)) and np.all(np.hypot(rel[:, 0], rel[:, 1]) <= 0.02)
    assert w.cfg.start != prof.env.start and env.cfg.start == prof.env.start  # the profile is untouched


@pytest.mark.slow
def test_training_with_a_curriculum_starts_episodes_near_the_pad_then_from_env_start(tmp_path, monkeypatch):
    starts = []
    real_set_start = TornadoVecEnv.set_start
    monkeypatch.setattr(TornadoVecEnv, "set_start", lambda self, s: (starts.append(s), real_set_start(self, s)))
    cur = {"height_above_pad_m": [0.1, 0.15], "radius_m": [0.0, 0.05], "full_at": 0.5}
    prof = parse_profile({**TINY, "train": {**TINY["train"], "steps": 2000, "curriculum": cur}})
    train(prof, tmp_path)
    assert starts[0].height_above_pad_m == (0.1, 0.15) and starts[-1] == prof.env.start
    highs = [s.height_above_pad_m[1] for s in starts]
    assert highs == sorted(highs) and len(set(highs)) > 10  # it moved step by step, never back
