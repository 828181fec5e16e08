"""What a training run ends with: the chosen actor, its results table, its model card; and the seeds table.

:func:`finish_run` turns a training run folder into an agent ready to bundle:
    ``agent.safetensors``   the actor at the end of training (``final.safetensors``): with the
                            training-time evaluation's 160 episodes, ``best.safetensors`` picks
                            among actors whose offsets differ less than that evaluation resolves;
    ``evaluation/``         an eval run folder of it over the results table's ten scenarios, on an
                            evaluation seed that training never used
                            (``tornado report RUN/evaluation`` reads it);
    ``results.csv``         per scenario: success with its 95 % Wilson interval, the touchdown offset
                            [cm] over the landings, the success bar and whether it is met;
    ``MODEL_CARD.md``       the card, with Hugging Face metadata, from the above and the run's profile.

:func:`seeds_table` puts several runs' ``results.csv`` side by side (``tornado train --seeds N``),
and :func:`chosen_seed` says which to bundle.
"""

from __future__ import annotations

import platform
import shutil
import textwrap
from collections.abc import Callable
from pathlib import Path

import pandas as pd
import yaml

from tornadodrone import jsonfile
from tornadodrone.errors import written_whole
from tornadodrone.evaluation.suite import run_suite
from tornadodrone.policy.agent import Agent
from tornadodrone.profiles import TABLE_SCENARIOS, load_profile, resolve_scenarios

# The success each scenario must reach, 500 episodes on an unseen evaluation seed: the project's
# bars for the agent (the paper reports no success rates; these ask for landing as reliably as
# the re-tuned baseline does, with the chases, the hardest pads, allowed 5 %).
SUCCESS_BARS = {"SPL": 0.99, "LMPL": 0.98, "CMPL": 0.98, "CTL": 0.95, "SPL-WD-4500": 0.99, "SPL-WD-8500": 0.99,
                "LMPL-WD-4500": 0.97, "LMPL-WD-8500": 0.95, "CHASE": 0.95, "CHASE-WD-8500": 0.95}  # fmt: skip
# Evaluation seeds of the recipe's results: disjoint from training worlds (the run's seed draws its
# episodes from another stream) and from the training-time evaluation seed (policy.train.EVAL_SEED).
REPORT_SEED = 101
RESULT_COLUMNS = ["scenario", "episodes", "success_pct", "success_ci_low_pct", "success_ci_high_pct", "landed",
                  "offset_mean_cm", "offset_std_cm", "bar_pct", "meets_bar"]  # fmt: skip


def evaluate_agent(
    actor: Path,
    out_dir: Path,
    episodes: int,
    seed: int = REPORT_SEED,
    on_step: Callable[[str, int, int], None] | None = None,
) -> pd.DataFrame:
    """Fly ``actor`` over the results table's scenarios into the eval run folder ``out_dir``; one row per scenario."""
    agent = Agent.load(actor)
    profiles = [agent.fit(load_profile(p)) for p in resolve_scenarios("table")]
    results = run_suite(profiles, lambda prof: (lambda n, dt: agent), "eval", out_dir, episodes, seed, on_step,
                        {"policy": str(actor), "physics": "numpy"})  # fmt: skip
    rows = []
    for r in results:
        s = r.summary
        bar = SUCCESS_BARS.get(r.name)
        lo, hi = s["success_ci95"]
        rows.append({"scenario": r.name, "episodes": s["episodes"], "success_pct": 100 * s["success_rate"],
                     "success_ci_low_pct": 100 * lo, "success_ci_high_pct": 100 * hi,
                     "landed": int(s["successes"]),
                     "offset_mean_cm": s["precision_cm"]["mean"], "offset_std_cm": s["precision_cm"]["std"],
                     "bar_pct": None if bar is None else 100 * bar,
                     "meets_bar": None if bar is None else bool(s["success_rate"] >= bar)})  # fmt: skip
    return pd.DataFrame(rows, columns=RESULT_COLUMNS)


def results_markdown(table: pd.DataFrame) -> str:
    """The results table as markdown: success [95 % CI] against its bar, offset mean ± std."""
    lines = ["| scenario | success [95 % CI] | bar | offset (cm) |", "|---|---|---|---|"]
    for r in table.itertuples():
        mark = "" if r.meets_bar is None else (" ✓" if r.meets_bar else " ✗")
        bar = "-" if r.bar_pct is None or pd.isna(r.bar_pct) else f"{r.bar_pct:.0f} %{mark}"
        off = "-" if pd.isna(r.offset_mean_cm) else f"{r.offset_mean_cm:.2f} ± {r.offset_std_cm:.2f}"
        lines.append(f"| {r.scenario} | {r.success_pct:.1f} % [{r.success_ci_low_pct:.1f}–{r.success_ci_high_pct:.1f}]"
                     f" | {bar} | {off} |")  # fmt: skip
    return "\n".join(lines) + "\n"


def finish_run(
    run_dir: Path,
    episodes: int | None = None,
    seed: int = REPORT_SEED,
    on_step: Callable[[str, int, int], None] | None = None,
) -> pd.DataFrame | None:
    """Write ``agent.safetensors``, ``evaluation/``, ``results.csv`` and ``MODEL_CARD.md`` into a trained run.

    ``episodes`` None takes the run profile's ``train.final_eval_episodes``; 0 evaluates nothing
    (the card then has no results) and returns None.
    """
    run_dir = Path(run_dir)
    if episodes is None:
        episodes = load_profile(run_dir / "profile.yaml").train.final_eval_episodes
    with written_whole(run_dir / "agent.safetensors") as tmp:  # a full disk leaves the earlier agent as it was
        shutil.copyfile(run_dir / "final.safetensors", tmp)
    evaluation = run_dir / "evaluation"
    if evaluation.exists():  # a resumed run's earlier evaluation is of an earlier actor
        shutil.rmtree(evaluation)
    (run_dir / "results.csv").unlink(missing_ok=True)
    table = None
    if episodes:
        table = evaluate_agent(run_dir / "agent.safetensors", evaluation, episodes, seed, on_step)
        table.to_csv(run_dir / "results.csv", index=False, float_format="%.4g")
    (run_dir / "MODEL_CARD.md").write_text(card_text(run_dir, table, episodes, seed))
    return table


def _metadata(table: pd.DataFrame, episodes: int, seed: int, name: str) -> str:
    """Hugging Face model-card metadata (YAML front matter) with the results as ``model-index``."""
    metrics = []
    for r in table.itertuples():
        metrics.append({"type": "success_rate", "name": f"{r.scenario} success (%)", "value": round(r.success_pct, 1)})
        if not pd.isna(r.offset_mean_cm):
            metrics.append({"type": "touchdown_offset_cm", "name": f"{r.scenario} mean touchdown offset (cm)",
                            "value": round(r.offset_mean_cm, 2)})  # fmt: skip
    meta = {
        "license": "mit",
        "library_name": "tornadodrone",
        "tags": ["reinforcement-learning", "td3", "stable-baselines3", "robotics", "drone", "crazyflie",
                 "gymnasium", "TornadoLanding-v0"],  # fmt: skip
        "model-index": [{"name": name, "results": [{
            "task": {"type": "reinforcement-learning", "name": "landing on a moving, windy platform"},
            "dataset": {"type": "TornadoLanding-v0",
                        "name": f"TornadoLanding-v0 table scenarios, {episodes} episodes each, seed {seed}"},
            "metrics": metrics}]}],
    }  # fmt: skip
    return "---\n" + yaml.safe_dump(meta, sort_keys=False, allow_unicode=True) + "---\n"


def card_text(run_dir: Path, table: pd.DataFrame | None, episodes: int, seed: int) -> str:
    """The model card of ``run_dir/agent.safetensors``: how it was made, how it flies, what it is."""
    agent = Agent.load(run_dir / "agent.safetensors")
    card = agent.actor.card
    train = jsonfile.loads((run_dir / "train.json").read_text()) if (run_dir / "train.json").is_file() else {}
    profile_text = agent.actor.meta.get("profile", "")
    trained = yaml.safe_load(profile_text) or {}
    env, tc = trained.get("env", {}), trained.get("train", {})
    realism = env.get("realism", {})
    realism_name = realism.get("name", "custom") if isinstance(realism, dict) else str(realism)
    guidance = ", ".join(f"{k} {v}" for k, v in agent.guidance.model_dump().items() if v is not None)
    name = trained.get("name", "tornado")
    choice = (f"the actor at the end of training; the training-time evaluations (every "
              f"{tc.get('eval_every_steps')} steps: {', '.join(tc.get('eval_scenarios', []))}, "
              f"{tc.get('eval_episodes')} episodes each, seed 1000) are in `evals.csv`")  # fmt: skip
    if agent.action_mode == "residual":
        actions = (f"each action is a residual of up to {agent.action_scale_m} m per axis on the position target "
                   f"of a guidance law that the file carries ({guidance})")  # fmt: skip
    else:
        actions = f"each action moves the position target up to {agent.action_scale_m} m per axis from the drone"
    if table is None:
        meta = _metadata(pd.DataFrame(columns=RESULT_COLUMNS), 0, seed, name)
        results = "Not evaluated after training.\n"
    else:
        met = table["meets_bar"].dropna()
        missed = [r.scenario for r in table.itertuples() if r.meets_bar is False]
        verdict = f"misses the success bar on {', '.join(missed)}" if missed else f"meets all {len(met)} success bars"
        meta = _metadata(table, episodes, seed, name)
        results = f"""The ten scenarios of the results table, {episodes} episodes each, on evaluation seed {seed}
(never used in training), each scenario in its own realism. Success with its 95 % Wilson
interval; touchdown offset over the landings. The agent {verdict}.

{results_markdown(table)}"""
    intro = textwrap.fill(
        f"A TD3 actor (stable-baselines3 `MlpPolicy`, ReLU hidden layers {tc.get('net_arch')}, tanh output) in a "
        f"pickle-free safetensors file. It flies a Crazyflie 2.x through the `{env.get('controller')}` controller "
        f"at {agent.policy_hz} Hz: {actions}.", width=100, break_on_hyphens=False)  # fmt: skip
    return f"""{meta}
# TornadoDrone agent `{trained.get("name", "?")}`, seed {card.get("seed", train.get("seed"))}

{intro}

## Training

| | |
|---|---|
| profile | `{trained.get("name")}` (resolved below) |
| world | realism `{realism_name}`, {env.get("physics_hz")} Hz physics |
| steps | {card.get("steps")} env steps at this actor, {train.get("steps")} in the run |
| wall time | {train.get("wall_s", 0) / 60:.1f} min for the run, on {train.get("machine", platform.platform())} |
| actor | {choice} |

## Results

{results}
## Limits

- Trained and evaluated in simulation only: the calibrated realism is fitted to real Crazyflie 2.1
  flights, but the agent has not flown a real drone.
- The network shapes a hand-written guidance law; `tornado eval --zero-residual` flies the law alone.
- Observations are clipped to the profile's ranges; far from the pad the law, not the network, decides.

## Resolved training profile

```yaml
{profile_text}```
"""


def seeds_table(tables: dict[int, pd.DataFrame]) -> pd.DataFrame:
    """One row per scenario, per seed its success [%] and offset [cm], and whether every seed meets the bar."""
    rows = []
    for name in dict.fromkeys(n for t in tables.values() for n in t["scenario"]):
        row: dict = {"scenario": name}
        met = []
        for seed, t in tables.items():
            r = t[t["scenario"] == name].iloc[0]
            row[f"seed {seed} success_pct"] = round(float(r["success_pct"]), 1)
            row[f"seed {seed} offset_cm"] = round(float(r["offset_mean_cm"]), 2)
            met.append(r["meets_bar"])
        bar = SUCCESS_BARS.get(name)
        row["bar_pct"] = None if bar is None else 100 * bar
        row["all_meet_bar"] = None if any(m is None or pd.isna(m) for m in met) else bool(all(met))
        rows.append(row)
    return pd.DataFrame(rows)


def chosen_seed(tables: dict[int, pd.DataFrame]) -> tuple[int, str]:
    """The seed to bundle, and why: the most bars met, then the highest mean success, then the smallest mean offset.

    ``tables`` are the runs' own results (evaluation seed :data:`REPORT_SEED`), so the choice never
    sees the seeds a published comparison is flown on (201-203).
    """

    def key(seed: int) -> tuple[float, float, float]:
        t = tables[seed]
        return (-float(t["meets_bar"].fillna(False).astype(bool).sum()), -float(t["success_pct"].mean()),
                float(t["offset_mean_cm"].mean()))  # fmt: skip

    best = min(tables, key=key)
    bars, success, offset = key(best)
    return best, (f"seed {best}: {-bars:.0f} of {len(tables[best])} bars met, mean success {-success:.2f} %, "
                  f"mean offset {offset:.2f} cm (evaluation seed {REPORT_SEED})")  # fmt: skip


def seeds_markdown(table: pd.DataFrame) -> str:
    """The seeds table as markdown: per seed ``success % · offset cm``; the bar and whether all seeds meet it."""
    seeds = [c.split()[1] for c in table.columns if c.endswith("success_pct")]
    head = "| scenario | " + " | ".join(f"seed {s}" for s in seeds) + " | bar | all seeds meet it |"
    lines = [head, "|---" * (len(seeds) + 3) + "|"]
    for r in table.to_dict("records"):
        cells = [f"{r[f'seed {s} success_pct']:.1f} % · {r[f'seed {s} offset_cm']:.2f} cm" for s in seeds]
        bar = "-" if r["bar_pct"] is None or pd.isna(r["bar_pct"]) else f"{r['bar_pct']:.0f} %"
        ok = "-" if r["all_meet_bar"] is None else ("yes" if r["all_meet_bar"] else "no")
        lines.append(f"| {r['scenario']} | " + " | ".join(cells) + f" | {bar} | {ok} |")
    return "\n".join(lines) + "\n"


__all__ = ["REPORT_SEED", "SUCCESS_BARS", "TABLE_SCENARIOS", "chosen_seed", "evaluate_agent", "finish_run",
           "seeds_table"]
