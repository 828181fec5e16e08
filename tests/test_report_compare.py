"""`tornado report` sets agent against baseline: paired differences, bootstrap intervals, winners, header, labels."""

import json
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from tornadodrone.cli import app
from tornadodrone.profiles import load_profile
from tornadodrone.report import figures
from tornadodrone.report.build import run_line
from tornadodrone.report.runs import EvalRun, ScenarioRun, load_run
from tornadodrone.report.tables import COMPARISON_COLUMNS, compare_episodes, comparison_table, winner

# One worker makes the run folders, once; they take seconds, so the inner loop leaves them out.
pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("report-compare-runs")]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """The bundled agent and the EKF+PID baseline on SPL, 8 episodes, evaluation seed 1."""
    root = tmp_path_factory.mktemp("compare")
    for command, name in (("eval", "agent"), ("baseline", "baseline")):
        res = CliRunner().invoke(app, [command, "--scenario", "spl", "--episodes", "8", "--seed", "1",
                                       "--out", str(root / name)])  # fmt: skip
        assert res.exit_code == 0, res.output
    return root


def loaded(folder: Path) -> EvalRun:
    run = load_run(folder)
    run.name = folder.name
    return run


def bootstrap(d: np.ndarray) -> tuple[float, float]:
    """The documented interval, written out: default_rng(0), 2000 resamples of the pairs, 2.5/97.5 percentiles."""
    idx = np.random.default_rng(0).integers(0, len(d), size=(2000, len(d)))
    lo, hi = np.percentile(d[idx].mean(axis=1), [2.5, 97.5])
    return lo, hi


def test_comparison_rows_are_the_paired_differences_of_the_episode_files(runs):
    table = comparison_table([loaded(runs / "agent"), loaded(runs / "baseline")])
    assert list(table.columns) == COMPARISON_COLUMNS
    assert len(table) == 1
    row = table.iloc[0]
    assert (row["scenario"], row["agent_run"], row["baseline_run"]) == ("SPL", "agent", "baseline: ekf-pid")
    assert row["pairing"] == "by seed"
    a = pd.read_csv(runs / "agent" / "spl" / "episodes.csv")
    b = pd.read_csv(runs / "baseline" / "spl" / "episodes.csv")
    pairs = a.merge(b, on="seed", suffixes=("_a", "_b"))
    assert len(pairs) == 8 == row["agent_episodes"] == row["baseline_episodes"]
    d_success = 100.0 * ((pairs["outcome_a"] == "success").astype(float) - (pairs["outcome_b"] == "success"))
    assert row["success_diff_pp"] == pytest.approx(d_success.mean())
    assert row["success_diff_pp"] == pytest.approx(row["agent_success_pct"] - row["baseline_success_pct"])
    both = (pairs["outcome_a"] == "success") & (pairs["outcome_b"] == "success")
    d_offset = (pairs["touchdown_offset_cm_a"] - pairs["touchdown_offset_cm_b"])[both].to_numpy()
    assert row["agent_landed"] == row["baseline_landed"] == both.sum()
    assert len(d_offset) >= 2  # the bundled agent and the baseline both land SPL: an interval to check
    assert row["offset_diff_cm"] == pytest.approx(d_offset.mean())
    assert row["offset_diff_cm"] == pytest.approx(row["agent_offset_cm"] - row["baseline_offset_cm"])
    for metric, d in (("success_diff", d_success.to_numpy()), ("offset_diff", d_offset)):
        lo, hi = row[f"{metric}_ci_low"], row[f"{metric}_ci_high"]
        assert (lo, hi) == pytest.approx(bootstrap(d))
        assert lo <= d.mean() <= hi
    lo, hi = row["offset_diff_ci_low"], row["offset_diff_ci_high"]
    assert row["winner"] == ("agent" if hi < 0 else "baseline" if lo > 0 else "tie")


def episodes(seeds, offsets_cm, outcomes=None) -> pd.DataFrame:
    offsets_cm = np.asarray(offsets_cm, dtype=float)
    outcomes = ["success"] * len(offsets_cm) if outcomes is None else list(outcomes)
    offsets_cm = np.where(np.array(outcomes) == "success", offsets_cm, np.nan)
    return pd.DataFrame({"seed": np.asarray(seeds, dtype=np.uint64), "outcome": outcomes,
                         "touchdown_offset_cm": offsets_cm})  # fmt: skip


def run(kind: str, name: str, controller: str, ep: pd.DataFrame) -> EvalRun:
    folder = Path(name)
    return EvalRun(folder, kind, controller, {"SPL": ScenarioRun("SPL", folder, ep, {})}, name=name)


SEEDS = np.arange(40, dtype=np.uint64) * 7919 + 2**63  # uint64 episode seeds, some above int64's range
BASE = np.random.default_rng(5).uniform(3.0, 5.0, 40)
NOISE = np.random.default_rng(6).uniform(-0.2, 0.2, 40)


@pytest.mark.parametrize(
    "agent_cm, side",
    [
        (BASE - 1.0 + NOISE, "agent"),  # 1 cm closer on every episode: the agent's
        (BASE + 1.0 + NOISE, "baseline"),
        (BASE + np.where(np.arange(40) % 2, 1.0, -1.0), "tie"),  # +1 and -1 cm in turn: mean 0
    ],
)
def test_offset_winner_only_where_the_interval_excludes_zero(agent_cm, side):
    order = np.random.default_rng(7).permutation(40)  # the baseline's rows in another order: paired by seed
    base = episodes(SEEDS[order], BASE[order])
    row = compare_episodes(episodes(SEEDS, agent_cm), base)
    d = agent_cm - BASE
    assert row["pairing"] == "by seed" and row["agent_landed"] == 40
    assert row["offset_diff_cm"] == pytest.approx(d.mean(), abs=1e-12)
    lo, hi = row["offset_diff_ci_low"], row["offset_diff_ci_high"]
    assert (lo, hi) == pytest.approx(bootstrap(d))
    assert lo <= d.mean() <= hi
    assert row["winner"] == side
    assert (side == "tie") == (lo < 0 < hi)
    assert row["success_diff_pp"] == 0.0 and row["success_winner"] == "tie"


def test_success_difference_and_winner_and_offset_over_episodes_both_landed():
    outcomes = ["success", "timeout"] * 20
    row = compare_episodes(episodes(SEEDS, BASE - 0.5), episodes(SEEDS, BASE, outcomes))
    assert row["agent_success_pct"] == 100.0 and row["baseline_success_pct"] == 50.0
    assert row["success_diff_pp"] == 50.0
    assert 0 < row["success_diff_ci_low"] <= 50.0 <= row["success_diff_ci_high"]
    assert row["success_winner"] == "agent"
    assert row["agent_landed"] == row["baseline_landed"] == 20
    assert row["offset_diff_cm"] == pytest.approx(-0.5)
    assert row["agent_offset_cm"] == pytest.approx(BASE[::2].mean() - 0.5)
    flipped = compare_episodes(episodes(SEEDS, BASE, outcomes), episodes(SEEDS, BASE - 0.5))
    assert flipped["success_diff_pp"] == -50.0 and flipped["success_winner"] == "baseline"


def test_runs_that_share_no_episode_seed_are_compared_unpaired():
    agent = episodes(SEEDS, BASE - 1.0)
    base = episodes(SEEDS[:30] + np.uint64(1), BASE[:30], ["success"] * 20 + ["crash"] * 10)
    row = compare_episodes(agent, base)
    assert row["pairing"].startswith("unpaired")
    assert (row["agent_episodes"], row["baseline_episodes"]) == (40, 30)
    assert (row["agent_landed"], row["baseline_landed"]) == (40, 20)
    assert row["offset_diff_cm"] == pytest.approx((BASE - 1.0).mean() - BASE[:20].mean())
    assert row["success_diff_pp"] == pytest.approx(100.0 - 100.0 * 20 / 30)
    assert row["offset_diff_ci_low"] <= row["offset_diff_cm"] <= row["offset_diff_ci_high"]


def test_runs_pooled_over_evaluation_seeds_pair_on_the_episode_seed():
    pooled = np.concatenate([SEEDS, SEEDS + np.uint64(3)])  # two evaluation seeds' episodes in one run
    offsets = np.concatenate([BASE, BASE + 0.3])
    order = np.random.default_rng(8).permutation(80)
    row = compare_episodes(episodes(pooled, offsets - 1.0), episodes(pooled[order], offsets[order]))
    assert row["pairing"] == "by seed" and row["agent_episodes"] == 80
    assert row["offset_diff_cm"] == pytest.approx(-1.0) and row["winner"] == "agent"
    partial = compare_episodes(episodes(pooled, offsets - 1.0), episodes(SEEDS, BASE))
    assert partial["pairing"] == "by seed (40 of 80 / 40)" and partial["agent_episodes"] == 40


def test_winner_needs_an_interval():
    assert winner(float("nan"), float("nan"), lower_wins=True) == "n/a"
    assert winner(-2.0, -0.1, lower_wins=True) == "agent" and winner(-2.0, -0.1, lower_wins=False) == "baseline"
    assert winner(-0.1, 0.1, lower_wins=True) == "tie"
    one = compare_episodes(episodes(SEEDS[:1], [1.0]), episodes(SEEDS[:1], [2.0]))
    assert one["offset_diff_cm"] == -1.0 and one["winner"] == "n/a"  # one pair: no interval, no winner


def test_table_has_one_row_per_scenario_and_agent_baseline_pair():
    a1, a2 = run("eval", "a1", "agent", episodes(SEEDS, BASE - 1)), run("eval", "a2", "agent", episodes(SEEDS, BASE))
    b = run("baseline", "b", "ekf-pid", episodes(SEEDS, BASE))
    table = comparison_table([a1, a2, b])
    pairs = list(zip(table["agent_run"], table["baseline_run"], strict=True))
    assert pairs == [("a1: agent", "b: ekf-pid"), ("a2: agent", "b: ekf-pid")]
    assert list(table["winner"]) == ["agent", "tie"]
    assert comparison_table([a1, a2]).empty


def test_bootstrap_of_500_episode_runs_is_quick():
    rng = np.random.default_rng(1)
    seeds = np.arange(500, dtype=np.uint64)
    t0 = time.perf_counter()
    for _ in range(3):
        compare_episodes(episodes(seeds, rng.uniform(1, 5, 500)), episodes(seeds, rng.uniform(1, 5, 500)))
    assert time.perf_counter() - t0 < 3.0  # vectorised: about 0.05 s each; a Python loop over resamples takes seconds


def test_report_has_the_comparison_and_the_run_header(runs, tmp_path):
    out = tmp_path / "rep"
    res = CliRunner().invoke(app, ["report", str(runs / "agent"), str(runs / "baseline"), "--out", str(out)])
    assert res.exit_code == 0, res.output
    report = (out / "report.md").read_text()
    for name, kind, controller in (("agent", "eval", "agent"), ("baseline", "baseline", "ekf-pid")):
        realism = json.loads((runs / name / "run.json").read_text())["realism"]
        line = (f"- `{name}`: {kind}, controller {controller}, realism {realism}, evaluation seed 1, "
                "episodes per scenario 8")  # fmt: skip
        assert line in report.splitlines()
    assert "## Agent vs baseline" in report
    assert report.index("## Agent vs baseline") < report.index("## Table I")
    assert "success diff pp [95% CI]" in report and "offset diff cm [95% CI]" in report
    md = (out / "comparison.md").read_text()
    assert "| SPL | agent | baseline: ekf-pid | by seed | 8 |" in md
    csv = pd.read_csv(out / "comparison.csv")
    assert list(csv.columns) == COMPARISON_COLUMNS and list(csv["scenario"]) == ["SPL"]
    everything = report + "".join(p.read_text() for p in out.glob("*.md"))
    assert "agent (agent)" not in everything and "ekf-pid (baseline)" not in everything


def test_report_without_a_baseline_has_no_comparison(runs, tmp_path):
    out = tmp_path / "rep"
    res = CliRunner().invoke(app, ["report", str(runs / "agent"), "--out", str(out), "--format", "md"])
    assert res.exit_code == 0, res.output
    assert not (out / "comparison.md").exists() and "Agent vs baseline" not in (out / "report.md").read_text()


def test_run_figures_name_the_run(runs, tmp_path, monkeypatch):
    shown = []
    monkeypatch.setattr(figures, "save_figure", lambda fig, path: shown.append(fig) or path)
    sc = loaded(runs / "baseline").scenarios["SPL"]
    figures.trajectory_figure(sc, tmp_path / "t.png", "baseline: ekf-pid")
    figures.velocity_figure(sc, tmp_path / "v.png", "baseline: ekf-pid")
    for fig in shown:
        assert "baseline: ekf-pid" in fig._suptitle.get_text()
        legends = [t.get_text() for ax in fig.axes if ax.get_legend() for t in ax.get_legend().get_texts()]
        assert "drone (baseline: ekf-pid)" in legends
        figures.plt.close(fig)


def test_a_law_alone_run_is_a_reference_and_wins_as_law():
    agent = run("eval", "agent", "agent", episodes(SEEDS, BASE - 1.0))
    law = EvalRun(Path("law"), "eval", "agent", {"SPL": ScenarioRun("SPL", Path("law"), episodes(SEEDS, BASE), {})},
                  name="law", meta={"zero_residual": True})  # fmt: skip
    worse = EvalRun(Path("law2"), "eval", "agent",
                    {"SPL": ScenarioRun("SPL", Path("law2"), episodes(SEEDS, BASE - 2.0), {})},
                    name="law2", meta={"zero_residual": True})  # fmt: skip
    assert law.is_law and not agent.is_law and law.label == "law: agent law alone"
    table = comparison_table([agent, law, worse])
    assert list(zip(table["agent_run"], table["baseline_run"], table["winner"], strict=True)) == [
        ("agent", "law: agent law alone", "agent"), ("agent", "law2: agent law alone", "law")]
    assert comparison_table([law, worse]).empty  # two laws: no agent to compare


def test_an_ablation_run_is_a_reference_named_by_its_change():
    agent = run("eval", "agent", "agent", episodes(SEEDS, BASE - 1.0))
    ablated = EvalRun(Path("no-turn"), "eval", "agent",
                      {"SPL": ScenarioRun("SPL", Path("no-turn"), episodes(SEEDS, BASE), {})},
                      name="no-turn", meta={"guidance_changes": {"residual_xy_turn_window_s": 0.0}})  # fmt: skip
    assert ablated.is_ablation and ablated.is_reference and not agent.is_reference
    assert ablated.label == "no-turn: agent with residual_xy_turn_window_s=0.0"
    table = comparison_table([agent, ablated])
    assert list(zip(table["agent_run"], table["baseline_run"], table["winner"], strict=True)) == [
        ("agent", "no-turn: agent with residual_xy_turn_window_s=0.0", "agent")]  # the change costs precision


def test_baseline_guidance_changes_the_law_is_recorded_and_named_in_the_report(tmp_path):
    out = tmp_path / "fed"
    fed = ["--guidance", "feedback_gain=1", "--guidance", "feedback_damping_s=0.5"]
    res = CliRunner().invoke(app, ["baseline", "--scenario", "spl", "--episodes", "2", "--seed", "3", *fed,
                                   "--out", str(out)])  # fmt: skip
    assert res.exit_code == 0, res.output
    meta = json.loads((out / "run.json").read_text())
    assert meta["guidance_changes"] == {"feedback_gain": 1.0, "feedback_damping_s": 0.5}
    flown = load_profile(out / "spl" / "profile.yaml").baseline  # what the scenario flew, as its folder records it
    assert (flown.feedback_gain, flown.feedback_damping_s, flown.final_push_m) == (1.0, 0.5, 0.3)  # the tuning kept
    fed_run = load_run(out)
    assert fed_run.label == "fed: ekf-pid with feedback_gain=1.0, feedback_damping_s=0.5"
    assert "baseline, controller ekf-pid with feedback_gain=1.0, feedback_damping_s=0.5, realism" in run_line(fed_run)
    for bad, says in ((["--guidance", "residual_xy_gain=1"], "--guidance residual_xy_gain: not a baseline field"),
                      (["--guidance", "feedback_gain=-1"], "--guidance feedback_gain:")):  # fmt: skip
        res = CliRunner().invoke(app, ["baseline", "--scenario", "spl", "--episodes", "1", *bad])
        assert res.exit_code == 2 and says in res.output, res.output


def test_an_offset_agent_beside_a_residual_one_is_its_pure_drl_reference():
    def agent_run(name: str, mode: str, offsets_cm: np.ndarray) -> EvalRun:
        folder = Path(name)
        return EvalRun(folder, "eval", "agent", {"SPL": ScenarioRun("SPL", folder, episodes(SEEDS, offsets_cm), {})},
                       name=name, meta={"controller_config": {"action_mode": mode}})  # fmt: skip

    residual = agent_run("agent", "residual", BASE - 1.0)
    pure = agent_run("pure", "offset", BASE)
    better_pure = agent_run("pure2", "offset", BASE - 2.0)
    baseline = run("baseline", "baseline", "ekf-pid", episodes(SEEDS, BASE + 0.5))
    assert pure.action_mode == "offset" and baseline.action_mode is None
    table = comparison_table([residual, pure, better_pure, baseline])
    assert list(zip(table["agent_run"], table["baseline_run"], table["winner"], strict=True)) == [
        ("agent", "baseline: ekf-pid", "agent"), ("agent", "pure: agent", "agent"),
        ("agent", "pure2: agent", "pure-drl")]  # fmt: skip
    # without a residual agent the offset agents are the agents, each set against the baseline
    alone = comparison_table([pure, better_pure, baseline])
    assert list(zip(alone["agent_run"], alone["baseline_run"], strict=True)) == [
        ("pure: agent", "baseline: ekf-pid"), ("pure2: agent", "baseline: ekf-pid")]


def test_eval_guidance_changes_the_law_and_is_recorded(tmp_path):
    out = tmp_path / "ablation"
    res = CliRunner().invoke(app, ["eval", "--scenario", "spl", "--episodes", "2", "--seed", "3", "--guidance",
                                   "residual_xy_turn_window_s=0", "--guidance", "settle_speed_mps=null",
                                   "--out", str(out)])  # fmt: skip
    assert res.exit_code == 0, res.output
    meta = json.loads((out / "run.json").read_text())
    assert meta["guidance_changes"] == {"residual_xy_turn_window_s": 0.0, "settle_speed_mps": None}
    flown = meta["controller_config"]["guidance"]
    assert flown["residual_xy_turn_window_s"] == 0.0 and flown["settle_speed_mps"] is None
    for bad, says in ((["--guidance", "nope=1"], "--guidance nope: not a guidance field"),
                      (["--guidance", "lookahead_s=-1"], "--guidance lookahead_s:"),
                      (["--guidance", "lookahead_s"], "write FIELD=VALUE"),
                      (["--guidance", "lookahead_s=fast"], "is not a number or null"),
                      (["--guidance", "lookahead_s=0.2", "--guidance", "lookahead_s=0.9"], "given twice")):  # fmt: skip
        res = CliRunner().invoke(app, ["eval", "--scenario", "spl", "--episodes", "1", *bad])
        assert res.exit_code == 2 and says in res.output, res.output
