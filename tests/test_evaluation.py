"""The evaluator, the EKF + PID baseline and the eval/baseline commands."""

import json

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from tornadodrone.cli import app
from tornadodrone.ekf import EkfPidBaseline
from tornadodrone.ekf.baseline import make_pad_filter
from tornadodrone.env.observation import Measurement
from tornadodrone.evaluation.runner import run_scenario
from tornadodrone.policy.actor import random_actor
from tornadodrone.policy.agent import training_meta
from tornadodrone.profiles import BaselineConfig, EnvConfig, PadConfig, Profile, load_profile, resolve_scenarios


class OffsetLander:
    """Flies to a point 3 cm off the pad centre and descends onto it."""

    name = "offset-lander"

    def __init__(self, n, dt_s):
        pass

    def reset(self, mask, m):
        pass

    def describe(self):
        return {"name": self.name, "offset_m": 0.03}

    def targets(self, m: Measurement, active=None):
        aim = m.pad_pos + [0.03, 0.0, 0.0]
        xy_err = np.linalg.norm(aim[:, :2] - m.drone_pos[:, :2], axis=1)
        z = np.where(xy_err < 0.005, m.drone_pos[:, 2] - 0.1, m.pad_pos[:, 2] + 0.3)
        return np.column_stack([aim[:, :2], z])


def test_a_landing_3cm_off_reads_3cm(tmp_path):
    prof = Profile(name="SPL", env=EnvConfig(start={"radius_m": (0.0, 0.3)}))
    r = run_scenario(prof, OffsetLander, episodes=6, seed=0, out_dir=tmp_path)
    assert (r.episodes["outcome"] == "success").all()
    assert r.summary["precision_cm"]["mean"] == pytest.approx(3.0, abs=0.3)
    for name in ("profile.yaml", "episodes.csv", "traces.npz", "summary.json"):
        assert (tmp_path / name).is_file()
    assert load_profile(tmp_path / "profile.yaml") == prof
    traces = np.load(tmp_path / "traces.npz", allow_pickle=False)
    assert traces["drone_pos"].shape[1:] == (6, 3) and traces["active"].shape == traces["drone_pos"].shape[:2]
    on_csv = pd.read_csv(tmp_path / "episodes.csv")
    assert on_csv["touchdown_offset_cm"].mean() == pytest.approx(r.summary["precision_cm"]["mean"])


def test_kalman_filter_tracks_a_moving_pad():
    cfg = BaselineConfig()
    kf = make_pad_filter(1 / 30, cfg, np.zeros(3))
    rng = np.random.default_rng(0)
    for k in range(90):
        kf.predict()
        kf.update(np.array([0.3, -0.2, 0.0]) * (k + 1) / 30 + rng.normal(0, 0.001, 3))
    np.testing.assert_allclose(kf.x[3:], [0.3, -0.2, 0.0], atol=0.03)


@pytest.mark.parametrize("scenario, at_least", [("spl", 0.95), ("lmpl", 0.7)])
def test_baseline_lands(scenario, at_least):
    prof = load_profile(resolve_scenarios(scenario)[0])
    r = run_scenario(prof, lambda n, dt: EkfPidBaseline(n, dt, prof.baseline), episodes=30)
    assert r.summary["success_rate"] >= at_least


def test_same_seed_same_results_twice(tmp_path):
    prof = load_profile(resolve_scenarios("lmpl-wd-8500")[0])
    runs = [run_scenario(prof, lambda n, dt: EkfPidBaseline(n, dt, prof.baseline), episodes=12, seed=4,
                         out_dir=tmp_path / str(k)) for k in range(2)]  # fmt: skip
    assert (tmp_path / "0" / "episodes.csv").read_bytes() == (tmp_path / "1" / "episodes.csv").read_bytes()
    other = run_scenario(prof, lambda n, dt: EkfPidBaseline(n, dt, prof.baseline), episodes=12, seed=5)
    assert not other.episodes["seed"].equals(runs[0].episodes["seed"])


def test_scenarios_ship_with_realism_on():
    paths = resolve_scenarios("all")
    assert [p.stem for p in paths] == ["spl", "lmpl", "cmpl", "ctl", "spl-wd-4500", "spl-wd-8500",
                                       "lmpl-wd-4500", "lmpl-wd-8500"]  # fmt: skip
    for p in paths:
        prof = load_profile(p)
        real = prof.env.realism
        assert (real.mocap_noise_m, real.latency_s, real.mass_rand, real.motor_rand) == (0.001, 0.01, 0.1, 0.05)
        assert (real.latency_model, real.pad_velocity, real.command_latency_s) == ("delay", "mocap", 0.005)
        assert (real.velocity_tau_s, real.velocity_noise_mps, real.pad_velocity_tau_s) == (0.01, 0.01, 0.05)
        assert prof.env.episode_s == 20.0
        assert prof.env.wind.impeller.rpm == {"spl-wd-4500": 4500, "spl-wd-8500": 8500, "lmpl-wd-4500": 4500,
                                              "lmpl-wd-8500": 8500, "ctl": 4500}.get(p.stem, 0)  # fmt: skip


def one_line_error(result) -> str:
    lines = [ln for ln in result.output.splitlines() if ln.strip()]
    assert result.exit_code == 2 and len(lines) == 1 and "Traceback" not in result.output, result.output
    return lines[0]


def test_eval_refuses_missing_and_corrupt_policy(tmp_path):
    runner = CliRunner()
    assert "not found" in one_line_error(runner.invoke(app, ["eval", "--policy", str(tmp_path / "nope.safetensors")]))
    bad = tmp_path / "bad.safetensors"
    bad.write_bytes(b"\x08\x00\x00\x00\x00\x00\x00\x00garbage!")
    assert str(bad) in one_line_error(runner.invoke(app, ["eval", "--policy", str(bad)]))
    good = tmp_path / "good.safetensors"
    random_actor(meta=training_meta(Profile())).save(good)
    truncated = tmp_path / "truncated.safetensors"
    truncated.write_bytes(good.read_bytes()[:-40])
    assert str(truncated) in one_line_error(runner.invoke(app, ["eval", "--policy", str(truncated)]))


def test_unknown_scenario_is_one_line_error_listing_every_shipped_one():
    line = one_line_error(CliRunner().invoke(app, ["baseline", "--scenario", "nope"]))
    assert "no such scenario" in line and "chase-wd-8500" in line and "lmpl-wd-8500" in line


def test_eval_and_baseline_commands_write_run_folders(tmp_path):
    policy = tmp_path / "p.safetensors"
    random_actor(meta=training_meta(Profile())).save(policy)
    runner = CliRunner()
    res = runner.invoke(app, ["eval", "--policy", str(policy), "--scenario", "spl", "--episodes", "4",
                              "--out", str(tmp_path / "ev")])  # fmt: skip
    assert res.exit_code == 0, res.output
    assert "SPL" in res.output
    summary = json.loads((tmp_path / "ev" / "spl" / "summary.json").read_text())
    assert summary["episodes"] == 4 and summary["controller"] == "agent"
    res = runner.invoke(app, ["baseline", "--scenario", "lmpl", "--episodes", "4", "--out", str(tmp_path / "bl")])
    assert res.exit_code == 0, res.output
    assert json.loads((tmp_path / "bl" / "run.json").read_text())["scenarios"] == ["LMPL"]


def test_scenario_repeats_run_each_scenario_once_in_the_order_given(tmp_path):
    res = CliRunner().invoke(app, ["baseline", "--scenario", "chase", "--scenario", "spl", "--scenario", "chase",
                                   "--episodes", "2", "--seed", "1", "--out", str(tmp_path / "bl")])  # fmt: skip
    assert res.exit_code == 0, res.output
    assert json.loads((tmp_path / "bl" / "run.json").read_text())["scenarios"] == ["CHASE", "SPL"]
    (tmp_path / "mine.yaml").write_text("name: spl\n")  # a scenario of its own, named as the packaged SPL
    line = one_line_error(CliRunner().invoke(app, ["baseline", "--scenario", "spl", "--scenario",
                                                   str(tmp_path / "mine.yaml"), "--out", str(tmp_path / "b2")]))
    assert "mine.yaml" in line and "both named" in line and not (tmp_path / "b2").exists()


def test_actor_inference_batch_equals_single(tmp_path):
    actor = random_actor(seed=3, meta=training_meta(Profile()))
    obs = np.random.default_rng(0).uniform(-1, 1, (5, 15)).astype(np.float32)
    batch = actor.act(obs)
    assert batch.shape == (5, 3) and np.all(np.abs(batch) <= 1)
    np.testing.assert_allclose(actor.act(obs[2]), batch[2], rtol=1e-6)
    path = tmp_path / "a.safetensors"
    actor.save(path)
    from tornadodrone.policy import MlpActor

    np.testing.assert_array_equal(MlpActor.load(path).act(obs), batch)


def test_moving_pad_scenarios_really_move():
    prof = Profile(env=EnvConfig(pad=PadConfig(motions=["linear"])))
    r = run_scenario(prof, lambda n, dt: EkfPidBaseline(n, dt, prof.baseline), episodes=8)
    assert r.episodes["velocity_correlation"].notna().all()


def test_several_evaluation_seeds_pool_into_one_run(tmp_path):
    from tornadodrone.evaluation.runner import episode_seeds

    prof = load_profile(resolve_scenarios("lmpl")[0])
    pooled = run_scenario(prof, lambda n, dt: EkfPidBaseline(n, dt, prof.baseline), episodes=4, seed=[7, 8])
    alone = [run_scenario(prof, lambda n, dt: EkfPidBaseline(n, dt, prof.baseline), episodes=4, seed=s)
             for s in (7, 8)]  # fmt: skip
    assert pooled.summary["seed"] == [7, 8] and pooled.summary["episodes"] == 8
    want = np.concatenate([episode_seeds(7, 4), episode_seeds(8, 4)])
    assert (pooled.episodes["seed"].to_numpy().astype(np.uint64) == want).all()
    # each pooled episode is the episode its seed draws alone: the same outcome and offset
    alone_eps = pd.concat([a.episodes for a in alone], ignore_index=True)
    pd.testing.assert_series_equal(pooled.episodes["outcome"], alone_eps["outcome"])
    np.testing.assert_allclose(pooled.episodes["touchdown_offset_cm"], alone_eps["touchdown_offset_cm"], atol=1e-6)


def test_baseline_seeds_option_records_every_seed(tmp_path):
    res = CliRunner().invoke(app, ["baseline", "--scenario", "spl", "--episodes", "3", "--seed", "11", "--seeds", "3",
                                   "--out", str(tmp_path / "bl")])  # fmt: skip
    assert res.exit_code == 0, res.output
    assert "seeds 11-13, pooled" in " ".join(res.output.split())  # rich wraps a long tmp path where it likes
    run = json.loads((tmp_path / "bl" / "run.json").read_text())
    assert run["seed"] == [11, 12, 13] and run["episodes"] == {"SPL": 9}
    line = one_line_error(CliRunner().invoke(app, ["baseline", "--scenario", "spl", "--seeds", "2", "--workers", "2"]))
    assert "--seeds 2 with --workers 2" in line


def test_an_interrupted_suite_keeps_what_finished_as_a_run_a_report_reads(tmp_path):
    from tornadodrone.errors import Interrupted
    from tornadodrone.evaluation.suite import run_suite
    from tornadodrone.report.build import run_line
    from tornadodrone.report.runs import load_run

    profiles = [load_profile(p) for p in resolve_scenarios("table")][:3]
    calls = []

    def controller_for(prof):  # Ctrl-C while the second scenario starts
        calls.append(prof.name)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return lambda n, dt: EkfPidBaseline(n, dt, prof.baseline)

    with pytest.raises(Interrupted, match=r"holds the 1 of 3 scenarios that finished \(not run: LMPL, CMPL\)") as e:
        run_suite(profiles, controller_for, "baseline", tmp_path / "bl", 2, 1)
    assert e.value.exit_code == 130
    meta = json.loads((tmp_path / "bl" / "run.json").read_text())
    assert meta["scenarios"] == ["SPL"] and meta["interrupted"] == {"scenarios_not_run": ["LMPL", "CMPL"]}
    run = load_run(tmp_path / "bl")
    assert list(run.scenarios) == ["SPL"] and run_line(run).endswith("; interrupted, not run: LMPL, CMPL")
    calls.clear()
    calls.append("first")  # the next call is the second: interrupted before any scenario finished
    with pytest.raises(Interrupted, match="before the first scenario finished"):
        run_suite(profiles, controller_for, "baseline", tmp_path / "none", 2, 1)
    assert not (tmp_path / "none" / "run.json").exists()
