"""The recipe's end: the chosen actor, its results table with the bars, its model card, the seeds table,
and the guidance law flown alone (``--zero-residual``)."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from conftest import V1_POLICY
from typer.testing import CliRunner

from tornadodrone.cli import app
from tornadodrone.policy import BUNDLED_POLICY, Agent, PolicyError
from tornadodrone.policy.recipe import SUCCESS_BARS, chosen_seed, finish_run, seeds_markdown, seeds_table
from tornadodrone.policy.train import train
from tornadodrone.profiles import TABLE_SCENARIOS, parse_profile, resolve_scenarios

pytestmark = pytest.mark.xdist_group("tiny-recipe")

# A residual agent trained for seconds: its actor starts at zero (the law) and barely moves.
TINY = {
    "name": "tiny-recipe", "seed": 5,
    "env": {"controller": "crazyflie-pid", "action_mode": "residual", "action_scale_m": 0.1, "episode_s": 2.0},
    "train": {"steps": 192, "n_envs": 8, "net_arch": [16], "batch_size": 16, "learning_starts": 64,
              "buffer_size": 2000, "gradient_steps": 1, "eval_every_steps": 96, "eval_episodes": 2,
              "eval_scenarios": ["spl"], "checkpoint_every_s": 1000, "zero_init_actor": True,
              "final_eval_episodes": 2},
}  # fmt: skip


@pytest.fixture(scope="module")
def trained(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("recipe") / "run"
    train(parse_profile(TINY), folder)
    return folder


@pytest.fixture(scope="module")
def finished(trained, tmp_path_factory) -> tuple[Path, pd.DataFrame]:
    folder = tmp_path_factory.mktemp("finished") / "run"
    shutil.copytree(trained, folder)
    return folder, finish_run(folder, episodes=2)


def test_the_table_is_the_paper_eight_and_the_two_chases():
    names = [p.stem for p in resolve_scenarios("table")]
    assert tuple(names) == TABLE_SCENARIOS and len(names) == 10
    assert {n.upper() for n in TABLE_SCENARIOS} == set(SUCCESS_BARS)


@pytest.mark.slow
def test_finished_run_holds_the_chosen_actor_its_evaluation_and_card(finished):
    folder, table = finished
    assert (folder / "agent.safetensors").read_bytes() == (folder / "final.safetensors").read_bytes()
    assert list(table["scenario"]) == [n.upper() for n in TABLE_SCENARIOS]
    assert (table["episodes"] == 2).all()
    for r in table.itertuples():  # a bar is met exactly when the success reaches it
        assert r.meets_bar == (r.success_pct >= 100 * SUCCESS_BARS[r.scenario] - 1e-9)
    on_disk = pd.read_csv(folder / "results.csv")
    assert list(on_disk["scenario"]) == list(table["scenario"])
    run_json = yaml.safe_load((folder / "evaluation" / "run.json").read_text())
    assert run_json["kind"] == "eval" and run_json["seed"] == 101 and len(run_json["scenarios"]) == 10
    card = (folder / "MODEL_CARD.md").read_text()
    front = yaml.safe_load(card.split("---\n")[1])
    metrics = front["model-index"][0]["results"][0]["metrics"]
    assert front["license"] == "mit" and sum(m["type"] == "success_rate" for m in metrics) == 10
    assert "seed 5" in card and "tiny-recipe" in card and "| SPL |" in card
    assert "round" not in card.lower()


@pytest.mark.slow
def test_no_evaluation_still_gives_an_agent_and_a_card(trained, tmp_path):
    folder = tmp_path / "run"
    shutil.copytree(trained, folder)
    assert finish_run(folder, episodes=0) is None
    assert (folder / "agent.safetensors").is_file() and not (folder / "results.csv").exists()
    assert "Not evaluated after training" in (folder / "MODEL_CARD.md").read_text()


def _table(success: dict[str, float]) -> pd.DataFrame:
    return pd.DataFrame([{"scenario": n, "success_pct": 100 * s, "offset_mean_cm": 3.0,
                          "bar_pct": 100 * SUCCESS_BARS[n], "meets_bar": s >= SUCCESS_BARS[n]}
                         for n, s in success.items()])  # fmt: skip


def test_seeds_table_says_whether_every_seed_meets_each_bar():
    good = {"SPL": 1.0, "CHASE": 0.96}
    table = seeds_table({1: _table(good), 2: _table({"SPL": 1.0, "CHASE": 0.94})})
    assert dict(zip(table["scenario"], table["all_meet_bar"], strict=True)) == {"SPL": True, "CHASE": False}
    assert table.loc[table["scenario"] == "CHASE", "seed 2 success_pct"].item() == 94.0
    text = seeds_markdown(table)
    assert "| seed 1 | seed 2 |" in text and "| CHASE | 96.0 % · 3.00 cm | 94.0 % · 3.00 cm | 95 % | no |" in text
    # the seed meeting more bars is chosen, though another lands more often on average
    assert chosen_seed({1: _table({"SPL": 0.99, "CHASE": 0.95}), 2: _table({"SPL": 1.0, "CHASE": 0.945})})[0] == 1
    closer = _table(good).assign(offset_mean_cm=2.5)
    best, why = chosen_seed({1: _table(good), 2: closer})  # same bars and success: the smaller offset
    assert best == 2 and why.startswith("seed 2: 2 of 2 bars met") and "2.50 cm" in why


def test_law_only_flies_action_zero_and_an_offset_agent_has_no_law():
    agent = Agent.load(BUNDLED_POLICY)
    law = agent.law_only()
    obs = np.random.default_rng(0).uniform(-1, 1, (5, 15)).astype(np.float32)
    assert np.abs(agent.act(obs)).max() > 0 and not law.act(obs).any() and law.act(obs).shape == (5, 3)
    assert law.act(obs[0]).shape == (3,)
    assert law.describe()["zero_residual"] and not agent.describe()["zero_residual"]
    with pytest.raises(PolicyError, match="offset-mode"):
        Agent.load(V1_POLICY).law_only()


@pytest.mark.slow
def test_eval_zero_residual_records_it_and_lands_differently(tmp_path):
    runner = CliRunner()
    common = ["--scenario", "spl-wd-8500", "--episodes", "6", "--seed", "4"]
    assert runner.invoke(app, ["-q", "eval", *common, "--out", str(tmp_path / "full")]).exit_code == 0
    res = runner.invoke(app, ["-q", "eval", *common, "--zero-residual", "--out", str(tmp_path / "law")])
    assert res.exit_code == 0, res.output
    run_json = yaml.safe_load((tmp_path / "law" / "run.json").read_text())
    assert run_json["zero_residual"] is True and run_json["controller_config"]["zero_residual"] is True
    full = pd.read_csv(tmp_path / "full" / "spl-wd-8500" / "episodes.csv")
    law = pd.read_csv(tmp_path / "law" / "spl-wd-8500" / "episodes.csv")
    assert list(full["seed"]) == list(law["seed"])  # the same episodes ...
    assert not np.allclose(full["touchdown_offset_cm"], law["touchdown_offset_cm"])  # ... flown differently
    bad = runner.invoke(app, ["eval", "--policy", str(V1_POLICY), "--zero-residual", *common])
    assert bad.exit_code == 2 and "offset-mode" in bad.output


@pytest.mark.slow
def test_train_seeds_writes_one_run_per_seed_and_the_seeds_table(tmp_path):
    profile = tmp_path / "tiny.yaml"
    profile.write_text(yaml.safe_dump({**TINY, "train": {**TINY["train"], "final_eval_episodes": 1}}))
    out = tmp_path / "seeds"
    res = CliRunner().invoke(app, ["-q", "train", "--profile", str(profile), "--seeds", "2", "--seed", "7",
                                   "--out", str(out)])  # fmt: skip
    assert res.exit_code == 0, res.output
    for seed in (7, 8):
        assert (out / f"seed-{seed}" / "agent.safetensors").is_file()
        assert yaml.safe_load((out / f"seed-{seed}" / "profile.yaml").read_text())["seed"] == seed
    table = pd.read_csv(out / "seeds.csv")
    assert len(table) == 10 and {"seed 7 success_pct", "seed 8 success_pct", "all_meet_bar"} <= set(table.columns)
    assert "| seed 7 | seed 8 |" in (out / "seeds.md").read_text()


def test_seeds_with_resume_is_refused_in_one_line(tmp_path):
    res = CliRunner().invoke(app, ["train", "--resume", str(tmp_path), "--seeds", "2"])
    assert res.exit_code == 2 and "--seeds" in res.output and "Traceback" not in res.output
