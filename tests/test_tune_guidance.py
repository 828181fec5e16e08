"""scripts/tune_guidance.py: a trained network's guidance law chosen on a selection seed, and the rule it shares."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import V1_POLICY

from tornadodrone.policy import BUNDLED_POLICY, Agent

SCRIPTS = Path(__file__).resolve().parents[1] / "scripts"
sys.path.insert(0, str(SCRIPTS))

from select_actor import choose, closer_count  # noqa: E402
from tune_guidance import DEFAULT_GRID, LATER_FIELDS, LATER_STAGES, candidates, parse_grid, stage_grids  # noqa: E402

from tornadodrone.profiles import GuidanceConfig  # noqa: E402


def run(*args: str) -> subprocess.CompletedProcess:
    cmd = [sys.executable, str(SCRIPTS / "tune_guidance.py"), *args]
    return subprocess.run(cmd, capture_output=True, text=True, check=False)


def test_success_comes_first_then_the_offset_within_one_episode():
    # 10 scenarios x 100 episodes: one episode is 0.001 of mean success
    results = [(0.990, 1.0, "lands less"), (0.999, 3.0, "tied, far"), (1.000, 2.5, "best, far"), (0.9995, 2.0, "tied")]
    assert choose(results, episodes=100, tie_episodes=1)[2] == "tied"
    assert choose(results, episodes=100, tie_episodes=0)[2] == "best, far"
    assert choose(results, episodes=100, tie_episodes=20)[2] == "lands less"


def test_among_the_tied_more_scenarios_closer_than_the_baseline_beats_a_smaller_mean():
    baseline = {"SPL": (1.0, 0.2), "CHASE": (1.0, 0.7), "LMPL": (1.0, 2.0)}
    per = {"mean": {"SPL": (1.0, 0.3), "CHASE": (1.0, 1.3), "LMPL": (1.0, 1.0)},  # closer on 1, mean 0.87
           "closer": {"SPL": (1.0, 0.3), "CHASE": (1.0, 0.6), "LMPL": (1.0, 1.9)},  # closer on 2, mean 0.93
           "lands less": {"SPL": (0.9, 0.1), "CHASE": (1.0, 0.1), "LMPL": (1.0, 0.1)}}  # fmt: skip
    assert closer_count(per["closer"], baseline) == 2 and closer_count(per["mean"], baseline) == 1
    results = [(float(np.mean([v[0] for v in p.values()])), float(np.mean([v[1] for v in p.values()])), name)
               for name, p in per.items()]  # fmt: skip
    assert choose(results, episodes=100, tie_episodes=1, closer=lambda name: closer_count(per[name], baseline)) \
        == results[1]  # fmt: skip
    assert choose(results, episodes=100, tie_episodes=1)[2] == "mean"  # --mean-only
    # a tie on the count falls back to the mean
    assert choose(results[:1] + results[2:], episodes=100, tie_episodes=1, closer=lambda name: 1)[2] == "mean"


def test_the_grid_keeps_the_trained_law_first_and_refuses_a_bad_entry():
    base = Agent.load(BUNDLED_POLICY).guidance
    grid = parse_grid(["lookahead_s=0.4,0.5", "descend_radius_m=0.1",
                       f"descend_radius_speed_s={base.descend_radius_speed_s}",
                       f"residual_xy_still_mps={base.residual_xy_still_mps}",
                       f"residual_xy_full_mps={base.residual_xy_full_mps}"])  # fmt: skip
    found = candidates(base, grid)
    assert found[0] == base and len(found) == len(set(map(repr, found)))  # the trained law once, first
    assert {g.lookahead_s for g in found} == {base.lookahead_s, 0.4, 0.5}
    for entry, word in [("radius=0.1", "FIELD one of"), ("lookahead_s=0.4,far", "not a comma-separated")]:
        with pytest.raises(ValueError, match=word):
            parse_grid([entry])


def test_the_staged_search_holds_the_actors_scales_then_flies_each_stage_on_the_choice_so_far():
    trained = GuidanceConfig(lookahead_s=0.45, descend_radius_m=0.25, descend_step_m=0.15)
    first, later, turn = stage_grids(DEFAULT_GRID, LATER_STAGES, trained)
    assert first["residual_xy_gain"] == (1.0,) and first["residual_z_still_gain"] == (1.0,)  # the actor's own
    assert first["settle_speed_mps"] == (None,) and first["residual_xy_turn_window_s"] == (0.0,)
    assert first["max_step_speed_s"] == (0.0, 0.8, 1.2)  # the turn stage's cap and push fly first too
    assert later == {"residual_xy_gain": (1.0, 0.5, 0.25), "residual_z_still_gain": (1.0, 0.5, 0.3),
                     "settle_speed_mps": (None, 0.1, 0.15)}  # fmt: skip
    assert turn == {"max_step_speed_s": (0.0, 0.8, 1.2), "final_push_m": (0.05, 0.2),
                    "residual_xy_turn_window_s": (0.0, 1.0)}  # fmt: skip
    quarter = GuidanceConfig(residual_xy_still_mps=0.03, residual_xy_full_mps=0.08, residual_xy_gain=0.25)
    assert stage_grids(DEFAULT_GRID, LATER_STAGES, quarter)[0]["residual_xy_gain"] == (0.25,)
    stage1 = candidates(trained, first)
    staged = {(g.residual_xy_gain, g.residual_z_still_gain, g.settle_speed_mps) for g in stage1}
    assert len(stage1) == 109 and staged == {(1.0, 1.0, None)}  # the trained law, then 108
    stage2 = candidates(stage1[7], later)
    assert len(stage2) == 27 and stage2[0] == stage1[7]  # the choice itself, then the 26 other combinations
    assert {(g.residual_xy_gain, g.residual_z_still_gain, g.settle_speed_mps) for g in stage2} == {
        (xy, z, v) for xy in (1.0, 0.5, 0.25) for z in (1.0, 0.5, 0.3) for v in (None, 0.1, 0.15)}
    unscaled = {"residual_xy_gain": 1.0, "residual_z_still_gain": 1.0, "settle_speed_mps": None}
    assert all(g.model_copy(update=unscaled) == stage1[7] for g in stage2)
    stage3 = candidates(stage2[5], turn)
    assert len(stage3) == 12 and stage3[0] == stage2[5]  # 11 more on the second stage's choice
    assert {g.residual_xy_turn_window_s for g in stage3} == {0.0, 1.0}
    assert all(g.residual_xy_gain == stage2[5].residual_xy_gain for g in stage3)
    # --full-grid: the trained law and every combination (counted, not built: 5832 validations take 40 s)
    assert math.prod(len(v) for v in DEFAULT_GRID.values()) == 5832
    assert stage_grids(DEFAULT_GRID, (), trained) == [DEFAULT_GRID]
    # a field the grid leaves out keeps the actor's own value
    grown = trained.model_copy(update={"descend_radius_speed_s": 1.0, "descend_radius_speed_above_mps": 0.5})
    assert {g.descend_radius_speed_s for g in candidates(grown, first)} == {1.0}
    assert LATER_FIELDS == LATER_STAGES[0]


@pytest.mark.slow
def test_writes_the_chosen_law_with_the_same_network_and_says_what_changed(tmp_path):
    out = tmp_path / "tuned.safetensors"
    g = Agent.load(BUNDLED_POLICY).guidance  # the other fields at the file's values: two settings to fly
    kept = [f"{k}={getattr(g, k)}" for k in ("residual_xy_gain", "descend_lookahead_s", "max_step_speed_s",
                                             "final_push_m", "residual_z_still_gain", "settle_speed_mps",
                                             "residual_xy_turn_window_s")]  # fmt: skip
    res = run(str(BUNDLED_POLICY), str(out), "--episodes", "2", "--grid", "lookahead_s=0.3",
              "--grid", "descend_radius_m=0.3", *(a for k in kept for a in ("--grid", k)))  # fmt: skip
    assert res.returncode == 0, res.stderr
    lines = res.stdout.strip().splitlines()
    assert lines[0].startswith("baseline: success") and "CHASE-WD-8500" in lines[0]
    assert lines[1].startswith("as trained: success") and lines[2].startswith("lookahead_s=0.3 descend_radius_m=0.3")
    assert "CHASE-WD-8500" in lines[1] and lines[1].endswith("]") and "closer than the baseline on" in lines[1]
    assert lines[-1].startswith("chosen: ") and " of 10; " in lines[-1]
    before, after = Agent.load(BUNDLED_POLICY), Agent.load(out)
    obs = np.random.default_rng(0).uniform(-1, 1, (8, 15)).astype(np.float32)
    np.testing.assert_array_equal(after.act(obs), before.act(obs))
    chosen = lines[-1].removeprefix("chosen: ").split(" (")[0]
    if chosen == "as trained":
        assert after.guidance == before.guidance
        assert after.actor.card.get("guidance_changes") == before.actor.card.get("guidance_changes")
    else:  # the line names the fields that changed; the file flies them and its card records them
        fields = {k: float(v) for k, v in (kv.split("=") for kv in chosen.split())}
        assert fields.get("lookahead_s", 0.3) == 0.3 and fields.get("descend_radius_m", 0.3) == 0.3  # the grid's
        assert {k: getattr(after.guidance, k) for k in fields} == fields
        assert {k: v["now"] for k, v in after.actor.card["guidance_changes"][-1].items()} == fields


def test_bad_input_is_one_line_and_writes_nothing(tmp_path):
    out = tmp_path / "x.safetensors"
    for args, word in [((str(V1_POLICY), str(out)), "offset mode"),
                       ((str(BUNDLED_POLICY), str(out), "--seed", "1"), "selection seed"),
                       ((str(BUNDLED_POLICY), str(out), "--grid", "wide=1"), "FIELD one of"),
                       ((str(tmp_path / "none.safetensors"), str(out)), "none.safetensors")]:  # fmt: skip
        res = run(*args)
        assert res.returncode == 2 and word in res.stderr and len(res.stderr.strip().splitlines()) == 1, res.stderr
        assert not out.exists()
