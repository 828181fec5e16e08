"""The agent as a controller: everything it flies with comes from its file; mismatches are refused."""

import json

import numpy as np
import pytest
import yaml
from conftest import V1_POLICY
from typer.testing import CliRunner

from tornadodrone.cli import app
from tornadodrone.env.action import PadTurnMemory, action_target
from tornadodrone.env.observation import measure, normalise
from tornadodrone.env.world import World
from tornadodrone.evaluation.runner import run_scenario
from tornadodrone.policy import BUNDLED_POLICY, Agent, PolicyError
from tornadodrone.policy.actor import random_actor
from tornadodrone.policy.agent import training_meta
from tornadodrone.profiles import EnvConfig, GuidanceConfig, ObservationConfig, Profile, load_profile, resolve_scenarios


def saved_actor(tmp_path, name="a.safetensors", drop=(), obs_dim=15, **env):
    meta = training_meta(Profile(env=EnvConfig(**env))) | {"obs_dim": str(obs_dim)}
    for key in drop:
        meta.pop(key)
    path = tmp_path / name
    random_actor(obs_dim=obs_dim, seed=2, meta=meta).save(path)
    return path


def one_line_error(result) -> str:
    lines = [ln for ln in result.output.splitlines() if ln.strip()]
    assert result.exit_code == 2 and len(lines) == 1 and "Traceback" not in result.output, result.output
    return lines[0]


def test_bundled_agent_flies_with_what_it_was_trained_with():
    agent = Agent.load(BUNDLED_POLICY)
    trained = yaml.safe_load(agent.actor.meta["profile"])["env"]
    assert agent.action_scale_m == trained["action_scale_m"] and agent.action_mode == trained["action_mode"]
    # the guidance flown is the trained one with the changes its card records (set_guidance.py), no other
    changed = {k: v["now"] for change in agent.actor.card.get("guidance_changes", []) for k, v in change.items()}
    assert agent.guidance == GuidanceConfig(**{**trained["guidance"], **changed})
    assert agent.policy_hz == 30
    assert agent.observation == ObservationConfig(**trained["observation"])
    assert agent.describe()["action_scale_m"] == agent.action_scale_m
    assert agent.describe()["policy"] == str(BUNDLED_POLICY)


@pytest.mark.parametrize("policy", ["bundled", "v1"])
def test_agent_targets_are_the_one_action_mapping(policy):
    agent = Agent.load(BUNDLED_POLICY if policy == "bundled" else V1_POLICY)
    prof = load_profile(resolve_scenarios("lmpl")[0])
    world = World(prof.env, n=4)
    world.reset(seeds=np.arange(4, dtype=np.uint64))
    m = measure(world, prof.env.realism)
    action = agent.actor.act(normalise(m.raw_obs, agent.observation))
    memory = PadTurnMemory.for_law(agent.guidance, agent.policy_hz) if agent.action_mode == "residual" else None
    turn = None if memory is None else memory.update(m.raw_obs)  # the bundled law's turn gate: its own memory
    expected = action_target(m.drone_pos, action, agent.action_scale_m, agent.action_mode, m.raw_obs, agent.guidance,
                             turn)  # fmt: skip
    np.testing.assert_array_equal(agent.targets(m), expected)
    if policy == "v1":  # the paper's offset mode
        np.testing.assert_array_equal(agent.targets(m), m.drone_pos + 0.25 * action)
    np.testing.assert_allclose(action_target(np.zeros(3), np.array([2.0, -3.0, 0.5]), 0.1), [0.1, -0.1, 0.05])


def test_agent_normalises_with_its_own_ranges_not_the_scenarios(tmp_path):
    path = saved_actor(tmp_path, observation=ObservationConfig(rel_position_xy_m=0.5))
    agent = Agent.load(path)
    raw = np.zeros((1, 15))
    raw[0, 9] = 0.25  # pad 0.25 m ahead in x
    assert agent.observe(raw)[0, 9] == pytest.approx(0.5)
    assert normalise(raw, ObservationConfig())[0, 9] == pytest.approx(0.25 / 3.0)
    prof = load_profile(resolve_scenarios("spl")[0])
    run_scenario(agent.fit(prof), lambda n, dt: agent, episodes=2, seed=0, out_dir=tmp_path / "run")
    flown = load_profile(tmp_path / "run" / "profile.yaml").env
    assert flown.observation.rel_position_xy_m == 0.5 and flown.action_scale_m == EnvConfig().action_scale_m


@pytest.mark.parametrize("missing", ["action_scale_m", "policy_hz", "profile"])
def test_actor_lacking_its_training_is_refused(tmp_path, missing):
    path = saved_actor(tmp_path, drop=[missing])
    with pytest.raises(PolicyError, match=missing) as exc:
        Agent.load(path)
    assert str(path) in str(exc.value) and "\n" not in str(exc.value)
    line = one_line_error(CliRunner().invoke(app, ["eval", "--policy", str(path), "--scenario", "spl"]))
    assert str(path) in line and missing in line


def test_nonsense_action_scale_is_refused(tmp_path):
    meta = {**training_meta(Profile()), "action_scale_m": "nan"}
    path = tmp_path / "nan.safetensors"
    random_actor(meta=meta).save(path)
    with pytest.raises(PolicyError, match="action_scale_m"):
        Agent.load(path)


def test_mismatched_policy_rate_is_refused_naming_file_and_scenario(tmp_path):
    path = saved_actor(tmp_path, policy_hz=60)
    line = one_line_error(CliRunner().invoke(app, ["eval", "--policy", str(path), "--scenario", "lmpl"]))
    assert str(path) in line and "LMPL" in line and "60 Hz" in line and "30 Hz" in line


def test_mismatched_observation_is_refused_naming_file_and_scenario(tmp_path):
    wrong_dim = saved_actor(tmp_path, "dim.safetensors", obs_dim=12)
    line = one_line_error(CliRunner().invoke(app, ["eval", "--policy", str(wrong_dim), "--scenario", "spl"]))
    assert str(wrong_dim) in line and "SPL" in line and "(12)" in line
    meta = {**training_meta(Profile()), "observation_layout": "rpy,vel,pad_rel_pos"}
    wrong_layout = tmp_path / "layout.safetensors"
    random_actor(meta=meta).save(wrong_layout)
    with pytest.raises(PolicyError, match="rpy,vel,pad_rel_pos") as exc:
        Agent.load(wrong_layout).check(Profile(name="CTL"))
    assert str(wrong_layout) in str(exc.value) and "CTL" in str(exc.value)


def test_eval_run_records_what_flew(tmp_path):
    out = tmp_path / "ev"
    res = CliRunner().invoke(app, ["eval", "--scenario", "spl", "--episodes", "2", "--seed", "1", "--out", str(out)])
    assert res.exit_code == 0, res.output
    flown = load_profile(out / "spl" / "profile.yaml").env
    agent = Agent.load(BUNDLED_POLICY)
    assert flown.action_scale_m == agent.action_scale_m and flown.observation == agent.observation
    assert flown.action_mode == agent.action_mode == "residual" and flown.guidance == agent.guidance
    run = json.loads((out / "run.json").read_text())
    assert run["controller"] == "agent" and run["seed"] == 1 and run["episodes"] == {"SPL": 2}
    cc = run["controller_config"]
    assert cc["action_scale_m"] == agent.action_scale_m and cc["policy_hz"] == 30
    assert cc["action_mode"] == "residual" and cc["guidance"] == agent.guidance.model_dump(mode="json")
    assert cc["observation"] == agent.observation.model_dump(mode="json")
    assert json.loads((out / "spl" / "summary.json").read_text())["controller_config"] == cc


def test_omitted_seed_is_drawn_saved_and_repeatable(tmp_path):
    runner = CliRunner()
    args = ["baseline", "--scenario", "spl", "--episodes", "2"]
    assert runner.invoke(app, [*args, "--out", str(tmp_path / "a")]).exit_code == 0
    seed = json.loads((tmp_path / "a" / "run.json").read_text())["seed"]
    assert isinstance(seed, int)
    assert runner.invoke(app, [*args, "--seed", str(seed), "--out", str(tmp_path / "b")]).exit_code == 0
    csv = [(tmp_path / d / "spl" / "episodes.csv").read_bytes() for d in "ab"]
    assert csv[0] == csv[1]
