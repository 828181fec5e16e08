"""tornado sweep on a local Ray: a 2-trial sweep, a sweep killed and resumed, bad sweep profiles."""

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
import yaml
from conftest import RAY_DEADLINE_S

from tornadodrone.policy import MlpActor

pytest.importorskip("ray")
pytestmark = pytest.mark.xdist_group("ray")  # one local Ray cluster at a time under `make test`

ROOT = Path(__file__).resolve().parents[1]

# A tiny task and budget: two evaluations of 4 episodes, checkpoints every half second.
TINY_BASE = {
    "name": "tiny",
    "seed": 3,
    "env": {
        "episode_s": 3.0, "action_scale_m": 0.25,
        "start": {"height_above_pad_m": [0.3, 0.4], "radius_m": [0.0, 0.15]},
    },
    "train": {
        "steps": 640, "n_envs": 16, "net_arch": [32, 32], "batch_size": 32, "learning_starts": 160,
        "gradient_steps": 1, "eval_every_steps": 320, "eval_episodes": 4, "eval_scenarios": ["spl"],
        "checkpoint_every_s": 0.2, "buffer_size": 5000,
    },
}  # fmt: skip


def write_sweep(tmp_path: Path, **sweep) -> Path:
    (tmp_path / "base.yaml").write_text(yaml.safe_dump(TINY_BASE))
    path = tmp_path / "sweep.yaml"
    path.write_text(yaml.safe_dump({"name": "tiny", "base": "base.yaml", **sweep}))
    return path


def tornado(*args: str, **kwargs) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(ROOT), "RAY_ADDRESS": ""}
    return subprocess.Popen([sys.executable, "-m", "tornadodrone.cli", *args], env=env, text=True, **kwargs)


@pytest.mark.slow
def test_two_trial_grid_sweep_writes_tables_aggregate_and_best_actor(tmp_path):
    from tornadodrone.sweep.cluster import shutdown
    from tornadodrone.sweep.run import run_sweep

    path = write_sweep(tmp_path, seeds=[1, 2], search={"space": {"train.learning_rate": {"grid": [0.001]}}})
    lines = []
    try:
        summary = run_sweep(path, tmp_path / "out", log=lines.append)
    finally:
        shutdown()
    out = tmp_path / "out"
    trials = pd.read_csv(out / "trials.csv")
    assert len(trials) == 2 and sorted(trials["seed"]) == [1, 2]
    assert (trials["status"] == "finished").all() and (trials["steps"] == 640).all()
    assert (trials["param:train.learning_rate"] == 0.001).all()
    assert trials["steps_per_s"].gt(0).all() and trials["wall_s"].gt(0).all()
    # Every evaluation reached Tune as it happened: two per trial.
    assert sum("eval:" in line for line in lines) == 4
    seeds = pd.read_csv(out / "seeds.csv")
    assert len(seeds) == 1 and seeds["n"].iloc[0] == 2
    assert seeds["success_mean"].iloc[0] == pytest.approx(trials["final_success"].mean())
    for name in ("trials.md", "seeds.md", "sweep.json"):
        assert (out / name).is_file()
    best = summary["best"]
    assert best["trial"] == trials.sort_values("score", ascending=False)["trial"].iloc[0]
    MlpActor.load(out / "best.safetensors")  # a valid actor file
    for trial in trials["trial"]:  # an ordinary training run folder per trial
        for name in ("profile.yaml", "progress.csv", "evals.csv", "train.json", "final.safetensors"):
            assert (out / "trials" / trial / "train" / name).is_file()

    from tornadodrone.report.sweep import build_sweep_report

    report = build_sweep_report(out, tmp_path / "report")
    assert (tmp_path / "report" / "figures" / "learning_curves.png").stat().st_size > 10_000
    assert "## Trials" in report.read_text()


@pytest.mark.slow
def test_optuna_search_with_asha_runs_its_trial_budget(tmp_path):
    space = {"train.learning_rate": {"loguniform": [1e-4, 3e-3]}, "train.batch_size": {"choice": [16, 32]}}
    path = write_sweep(tmp_path, seeds=[4], search={"method": "optuna", "trials": 2, "space": space},
                       early_stop={"grace_steps": 320, "reduction_factor": 2})  # fmt: skip
    proc = tornado("sweep", "--profile", str(path), "--out", str(tmp_path / "out"), stdout=subprocess.PIPE,
                   stderr=subprocess.PIPE)  # fmt: skip
    stdout, stderr = proc.communicate(timeout=RAY_DEADLINE_S)
    assert proc.returncode == 0, stderr[-2000:]
    trials = pd.read_csv(tmp_path / "out" / "trials.csv")
    assert len(trials) == 2 and set(trials["status"]) <= {"finished", "stopped"}
    assert (trials["status"] == "finished").any()  # the first trial has no one to trail
    assert trials["param:train.learning_rate"].between(1e-4, 3e-3).all()
    assert set(trials["param:train.batch_size"]) <= {16, 32} and (trials["seed"] == 4).all()
    for trial, lr in zip(trials["trial"], trials["param:train.learning_rate"], strict=True):
        trained = yaml.safe_load((tmp_path / "out" / "trials" / trial / "train" / "profile.yaml").read_text())
        assert trained["train"]["learning_rate"] == pytest.approx(lr)  # the trial trained what it reports


@pytest.mark.slow
def test_killed_sweep_resumes_and_finishes_every_trial(tmp_path):
    base = {**TINY_BASE, "train": {**TINY_BASE["train"], "steps": 3200}}
    path = write_sweep(tmp_path, seeds=[1, 2], resources={"max_concurrent": 1})
    (tmp_path / "base.yaml").write_text(yaml.safe_dump(base))
    out = tmp_path / "out"
    proc = tornado("sweep", "--profile", str(path), "--out", str(out), stdout=subprocess.PIPE,
                   stderr=subprocess.DEVNULL, start_new_session=True)  # fmt: skip
    first = None
    try:
        for line in proc.stdout:  # the first evaluation of the first trial reached Tune
            if " eval: " in line:
                first = line.split()[1]
                break
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the driver and the local Ray it started
        proc.wait(timeout=60)
    assert first is not None, "the sweep never reported an evaluation"
    assert not (out / "trials.csv").exists()
    done = tornado("sweep", "--resume", str(out), stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    stdout, stderr = done.communicate(timeout=RAY_DEADLINE_S)
    assert done.returncode == 0, stderr[-2000:]
    trials = pd.read_csv(out / "trials.csv").set_index("trial")
    assert len(trials) == 2 and (trials["status"] == "finished").all() and (trials["steps"] == 3200).all()
    # The killed trial continued from its training checkpoint, not from nothing.
    assert trials.loc[first, "resumed_from_steps"] > 0
    evals = pd.read_csv(out / "trials" / first / "train" / "evals.csv")
    assert evals["steps"].is_monotonic_increasing and evals["steps"].is_unique
    report = tornado("report", str(out), "--out", str(tmp_path / "report"), stdout=subprocess.PIPE,
                     stderr=subprocess.PIPE)  # fmt: skip
    assert report.wait(timeout=300) == 0, report.stderr.read()
    assert (tmp_path / "report" / "figures" / "learning_curves.png").is_file()


@pytest.mark.parametrize(
    ("sweep", "message"),
    [
        ({"seeds": [1], "steps": float("nan")}, "steps: must be a finite number"),
        ({"seedz": [1]}, "seedz: Extra inputs are not permitted"),
        ({"search": {"space": {"train.nope": {"grid": [1]}}}}, "search.space.train.nope: not a field"),
        ({"search": {"space": {"train.learning_rate": {"grid": [0.001, -1.0]}}}}, "value -1.0 rejected"),
        ({"search": {"method": "optuna", "space": {"train.gamma": {"grid": [0.9]}}}}, "cannot search a grid"),
        ({"seeds": [1, 2], "search": {"method": "optuna", "space": {"train.gamma": {"uniform": [0.9, 0.99]}}}},
         "optuna takes one seed"),
        ({"search": {"space": {"train.learning_rate": {"uniform": [0.001, 0.01]}}}}, "does not search"),
        ({"search": {"space": {"seed": {"grid": [5, 6]}}}}, "search.space.seed: the training seeds are `seeds`"),
        ({"search": {"space": {"train.learning_rate": {"grid": [0.001, 0.001]}}}}, "a value listed twice"),
    ],
)  # fmt: skip
def test_bad_sweep_profile_is_one_line_naming_file_and_field(tmp_path, sweep, message):
    from tornadodrone.sweep.config import SweepProfileError, load_sweep_profile

    path = write_sweep(tmp_path, **sweep)
    with pytest.raises(SweepProfileError) as err:
        load_sweep_profile(path)
    text = str(err.value)
    assert "\n" not in text and text.startswith(f"{path}: ") and message in text, text


def test_bad_sweep_profile_exits_2_with_one_line_before_ray_starts(tmp_path):
    path = write_sweep(tmp_path, seeds=[1, 1])
    proc = tornado("sweep", "--profile", str(path), "--out", str(tmp_path / "out"), stdout=subprocess.PIPE,
                   stderr=subprocess.PIPE)  # fmt: skip
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 2
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0] == f"error: {path}: seeds: seeds must be distinct", stderr
    assert not (tmp_path / "out").exists()  # nothing started


@pytest.mark.parametrize("path", sorted((ROOT / "profiles" / "sweep").glob("*.yaml")), ids=lambda p: p.name)
def test_shipped_sweep_profiles_validate_with_their_base(path):
    from tornadodrone.sweep.config import load_sweep_profile

    prof, base = load_sweep_profile(path)
    assert base.name == "tornado" and prof.seeds


@pytest.mark.parametrize("name", ["seeds", "search", "agent"])
def test_a_shipped_sweep_id_resolves_from_an_empty_folder(tmp_path, monkeypatch, name):
    """``tornado sweep --profile seeds`` outside a checkout reads the packaged copy and its base."""
    from tornadodrone.sweep.config import load_sweep_profile

    monkeypatch.chdir(tmp_path)
    prof, base = load_sweep_profile(name)
    assert prof.name == name and base.name == "tornado"


def test_a_base_given_as_a_training_profile_id_resolves(tmp_path, monkeypatch):
    from tornadodrone.sweep.config import load_sweep_profile

    monkeypatch.chdir(tmp_path)
    (tmp_path / "s.yaml").write_text(yaml.safe_dump({"name": "s", "base": "paper-td3", "seeds": [1]}))
    _, base = load_sweep_profile(tmp_path / "s.yaml")
    assert base.name == "paper-td3"


def test_missing_base_profile_names_it(tmp_path):
    path = tmp_path / "sweep.yaml"
    path.write_text(yaml.safe_dump({"base": "nowhere.yaml"}))
    proc = tornado("sweep", "--profile", str(path), stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 2 and len(stderr.strip().splitlines()) == 1 and "nowhere.yaml" in stderr


def test_aggregate_matches_hand_computed_statistics():
    from tornadodrone.sweep.results import aggregate

    a = aggregate([0.2, 0.4, 0.6, 0.8, float("nan")])
    assert a.n == 4 and a.mean == pytest.approx(0.5)
    assert a.std == pytest.approx(0.2581988897)
    half = 3.182446305 * 0.2581988897 / 2  # t(0.975, 3) * s / sqrt(n)
    assert a.ci95 == pytest.approx((0.5 - half, 0.5 + half))
    assert a.iqm == pytest.approx(0.5)  # the middle two of four
    assert aggregate([0.0, 0.0, 0.0, 1.0]).iqm == pytest.approx(0.0)
    assert json.dumps(aggregate([]).n) == "0"


def test_learning_curve_band_interpolates_within_each_seed_only():
    from tornadodrone.report.sweep import curve_band

    curves = pd.concat([pd.Series([0.0, 0.4], index=[100, 300], name="seed 1"),
                        pd.Series([0.2, 0.6, 1.0], index=[100, 200, 400], name="seed 2")], axis=1)  # fmt: skip
    steps, mean, std = curve_band(curves)
    assert list(steps) == [100, 200, 300, 400]
    assert mean == pytest.approx([0.1, 0.4, 0.6, 1.0])  # seed 1 at 200 is 0.2; at 400 it has no value
    assert std[0] == pytest.approx(0.1414213562) and std[3] == 0.0


def test_trial_profile_sets_dotted_fields_seed_and_threads():
    from tornadodrone.profiles import parse_profile
    from tornadodrone.sweep.config import trial_profile

    prof = trial_profile(parse_profile(TINY_BASE), {"train.learning_rate": 0.003, "env.action_scale_m": 0.2},
                         seed=9, steps=100, torch_threads=1)  # fmt: skip
    assert prof.train.learning_rate == 0.003 and prof.env.action_scale_m == 0.2
    assert prof.seed == 9 and prof.train.steps == 100 and prof.train.torch_threads == 1
    assert prof.train.batch_size == TINY_BASE["train"]["batch_size"]  # the rest is the base's


def test_an_unreachable_cluster_leaves_no_sweep_folder(tmp_path, monkeypatch):
    """The cluster is joined before anything is written, so a retry starts from a clean --out."""
    import tornadodrone.sweep.cluster as cluster
    from tornadodrone.errors import BadInputError
    from tornadodrone.sweep.run import run_sweep

    def unreachable(address=None, num_cpus=None):
        raise BadInputError(f"--address {address}: cannot connect to Ray (no GCS answered)")

    monkeypatch.setattr(cluster, "connect", unreachable)
    out = tmp_path / "runs" / "sweep"
    with pytest.raises(BadInputError, match="cannot connect"):
        run_sweep(write_sweep(tmp_path, seeds=[1]), out, address="10.255.255.1:6379")
    assert not (tmp_path / "runs").exists()  # nor the folder made above it
    (tmp_path / "kept").mkdir()
    with pytest.raises(BadInputError, match="cannot connect"):
        run_sweep(write_sweep(tmp_path, seeds=[1]), tmp_path / "kept", address="10.255.255.1:6379")
    assert (tmp_path / "kept").is_dir()  # an empty folder that was there stays


def test_a_sweep_into_a_folder_holding_files_is_refused(tmp_path):
    from tornadodrone.errors import BadInputError
    from tornadodrone.sweep.run import run_sweep

    out = tmp_path / "ev"
    out.mkdir()
    (out / "run.json").write_text("{}")  # an eval run folder, say
    with pytest.raises(BadInputError, match="already holds files"):
        run_sweep(write_sweep(tmp_path, seeds=[1]), out)
    assert sorted(p.name for p in out.iterdir()) == ["run.json"]


def test_resume_never_loads_tunes_pickles_and_plans_from_the_trial_folders(tmp_path):
    """A crafted ``ray/tuner.pkl`` runs nothing: resume reads trial.json files and the profile, and removes ray/."""
    import pickle

    from tornadodrone.sweep.run import TRIAL_ID, resume_plan, run_sweep

    out = tmp_path / "out"
    (out / "ray").mkdir(parents=True)
    write_sweep(out, seeds=[1, 2, 3])  # sweep.yaml and base.yaml, as a sweep folder holds them
    marker = tmp_path / "pwned"

    class Payload:
        def __reduce__(self):
            return (os.system, (f"touch {marker}",))

    (out / "ray" / "tuner.pkl").write_bytes(pickle.dumps(Payload()))
    for trial, seed, finished in (("a1", 1, True), ("b2", 2, False)):  # seed 3 never started
        run = out / "trials" / trial / "train"
        run.mkdir(parents=True)
        (out / "trials" / trial / "trial.json").write_text(json.dumps({"trial_id": trial, "seed": seed, "params": {}}))
        if finished:
            (run / "train.json").write_text(json.dumps({"steps": 10, "wall_s": 1.0}))
    from tornadodrone.sweep.config import load_sweep_profile

    prof, base = load_sweep_profile(out / "sweep.yaml")
    plan = resume_plan(prof, base, out)
    assert plan.new_samples == 0
    assert sorted((c["seed"], c.get(TRIAL_ID)) for c in plan.configs) == [(2, "b2"), (3, None)]
    # Every trial finished: resume writes the results without starting Ray, and never unpickles.
    (out / "trials" / "b2" / "train" / "train.json").write_text(json.dumps({"steps": 10, "wall_s": 1.0}))
    (out / "trials" / "c3" / "train").mkdir(parents=True)
    (out / "trials" / "c3" / "trial.json").write_text(json.dumps({"trial_id": "c3", "seed": 3, "params": {}}))
    (out / "trials" / "c3" / "train" / "train.json").write_text(json.dumps({"steps": 10, "wall_s": 1.0}))
    lines = []
    run_sweep(None, resume=out, log=lines.append)
    assert not marker.exists() and not (out / "ray").exists()
    assert "nothing to run" in lines[-1] and (out / "trials.csv").is_file()


@pytest.mark.parametrize(
    ("name", "content"),
    [
        ("trial.json", "{}"),
        ("trial.json", '{"trial_id": "t1", "seed": "one", "params": {}}'),
        ("train/evals.csv", b"\x00\xff\x00binary\x89PNG"),
        ("train/evals.csv", "steps,wall_s,mean\nmany,1.0,0.5\n"),
        ("train/train.json", '{"steps": "many", "wall_s": 1.0}'),
    ],
)  # fmt: skip
def test_a_malformed_trial_is_one_line_naming_its_file(tmp_path, name, content):
    from tornadodrone.sweep.results import SweepError, trials_table

    trial = tmp_path / "trials" / "t1"
    (trial / "train").mkdir(parents=True)
    (trial / "trial.json").write_text('{"trial_id": "t1", "seed": 1, "params": {}}')
    (trial / "train" / "evals.csv").write_text("steps,wall_s,mean,offset_cm\n100,2.0,0.5,3.0\n")
    target = trial / name
    target.write_bytes(content) if isinstance(content, bytes) else target.write_text(content)
    with pytest.raises(SweepError) as err:
        trials_table(tmp_path)
    assert str(target) in str(err.value) and "\n" not in str(err.value)


@pytest.mark.slow
def test_a_trial_asking_for_more_cpus_than_ray_has_is_one_line(tmp_path):
    from tornadodrone.errors import BadInputError
    from tornadodrone.sweep.cluster import shutdown
    from tornadodrone.sweep.run import run_sweep

    path = write_sweep(tmp_path, seeds=[1], resources={"cpus": 64})
    try:
        with pytest.raises(BadInputError, match=r"resources.cpus 64: a trial asks for more CPUs") as err:
            run_sweep(path, tmp_path / "runs" / "sweep")
    finally:
        shutdown()
    assert "\n" not in str(err.value) and not (tmp_path / "runs").exists()
