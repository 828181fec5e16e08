"""The residual action mode: action 0 flies the baseline's guidance law; the actor file says so."""

import json

import numpy as np
import pytest

from tornadodrone.ekf.baseline import EkfPidBaseline
from tornadodrone.env.action import (
    PadTurnMemory,
    action_target,
    feedback_step,
    guidance_target,
    residual_xy_turn_fraction,
    settle_hold,
)
from tornadodrone.env.observation import Measurement, measure
from tornadodrone.env.pad import LINEAR, PadState, reset_pad
from tornadodrone.env.reward import landing_reward
from tornadodrone.env.vec_env import TornadoVecEnv
from tornadodrone.env.world import World
from tornadodrone.evaluation.runner import run_scenario
from tornadodrone.link.pilot import FlightPilot
from tornadodrone.policy import Agent, PolicyError
from tornadodrone.policy.actor import MlpActor
from tornadodrone.policy.agent import training_meta
from tornadodrone.profiles import (
    EnvConfig,
    GuidanceConfig,
    PadConfig,
    Profile,
    RewardConfig,
    load_profile,
    parse_profile,
    resolve_scenarios,
    with_controller,
)


def zero_actor(profile: Profile) -> MlpActor:
    """An actor whose every action is 0 (its last layer zeroed, as ``zero_init_actor`` starts)."""
    rng = np.random.default_rng(0)
    return MlpActor([(rng.normal(size=(8, 15)), rng.normal(size=8)), (np.zeros((3, 8)), np.zeros(3))],
                    training_meta(profile))  # fmt: skip


def residual_profile(**guidance) -> Profile:
    return Profile(env=EnvConfig(controller="crazyflie-pid", action_mode="residual", action_scale_m=0.15,
                                 guidance=GuidanceConfig(**guidance)))  # fmt: skip


def test_guidance_law_descends_only_over_the_pad_and_caps_its_step():
    g = GuidanceConfig(lookahead_s=0.5, max_step_m=0.3, approach_height_m=0.35, descend_radius_m=0.2,
                       descend_step_m=0.15, final_height_m=0.08)  # fmt: skip
    drone = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.9], [0.0, 0.0, 0.55]])
    pad = np.array([[0.0, 0.0, 0.5], [0.0, 0.0, 0.5], [0.0, 0.0, 0.5]])
    vel = np.array([[0.2, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    t = guidance_target(drone, pad, vel, g)
    # over the pad (within 0.2 m of its predicted 0.1 m ahead): descend 0.15 m, aim ahead
    np.testing.assert_allclose(t[0], [0.1, 0.0, 0.85])
    # 1 m off: climb towards approach height, the step capped at 0.3 m
    assert np.linalg.norm(t[1] - drone[1]) == pytest.approx(0.3)
    assert t[1, 0] < 1.0
    # 5 cm above the top: push 5 cm under it
    np.testing.assert_allclose(t[2], [0.0, 0.0, 0.45])
    # a deeper push: 20 cm under it, the descent above final_height_m unchanged
    deep = guidance_target(drone, pad, vel, g.model_copy(update={"final_push_m": 0.2}))
    np.testing.assert_allclose(deep[2], [0.0, 0.0, 0.3])
    np.testing.assert_array_equal(deep[:2], t[:2])


def test_the_step_cap_grows_with_the_pad_speed_above_its_floor():
    fixed = GuidanceConfig(lookahead_s=0.55, max_step_m=0.3, approach_height_m=0.35, descend_radius_m=0.07)
    growing = fixed.model_copy(update={"max_step_speed_s": 0.8})
    drone = np.array([[0.0, 0.0, 0.85]] * 3)  # at the approach height, over the pad (the still one: descend 0.15 m)
    pad = np.array([[0.0, 0.0, 0.5]] * 3)
    vel = np.array([[0.0, 0.0, 0.0], [0.6, 0.0, 0.0], [0.0, 0.6, 0.0]])  # still, then 0.6 m/s pads: aim 0.33 m ahead
    step = np.linalg.norm(guidance_target(drone, pad, vel, growing) - drone, axis=1)
    fixed_step = np.linalg.norm(guidance_target(drone, pad, vel, fixed) - drone, axis=1)
    np.testing.assert_allclose(fixed_step, [0.15, 0.3, 0.3])  # a fixed cap: 0.3 m, short of the 0.33 m aim
    np.testing.assert_allclose(step, [0.15, 0.33, 0.33])  # 0.3 + 0.8 x 0.6 = 0.78 m: the aim itself
    floor = growing.model_copy(update={"max_step_speed_above_mps": 0.55})  # only 0.05 m/s counts: 0.34 m
    np.testing.assert_allclose(np.linalg.norm(guidance_target(drone, pad, vel, floor) - drone, axis=1),
                               [0.15, 0.33, 0.33])  # fmt: skip
    far = drone + np.array([[-1.0, 0.0, 0.0]])  # 1 m behind: the cap binds, 0.3 + 0.8 x 0.05 = 0.34 m
    np.testing.assert_allclose(np.linalg.norm(guidance_target(far, pad, vel, floor) - far, axis=1)[1:], 0.34)
    np.testing.assert_allclose(np.linalg.norm(guidance_target(far, pad, vel, growing) - far, axis=1)[1:], 0.78)


def test_descend_radius_grows_with_the_pad_speed():
    fixed = GuidanceConfig(lookahead_s=0.0, descend_radius_m=0.25)
    growing = fixed.model_copy(update={"descend_radius_speed_s": 0.45})
    drone = np.array([[0.0, 0.0, 0.85], [0.0, 0.0, 0.85]])  # at the approach height, 0.35 m above the top
    pad = np.array([[0.35, 0.0, 0.5], [0.35, 0.0, 0.5]])  # 0.35 m ahead: outside the fixed 0.25 m
    vel = np.array([[0.0, 0.0, 0.0], [0.0, 0.3, 0.0]])  # the second pad moves at 0.3 m/s: radius 0.385 m
    t_fixed, t_growing = guidance_target(drone, pad, vel, fixed), guidance_target(drone, pad, vel, growing)
    assert t_fixed[1, 2] == pytest.approx(0.85)  # fixed radius: holds the approach height
    assert t_growing[0, 2] == pytest.approx(t_fixed[0, 2])  # a still pad: no change
    assert t_growing[1, 2] < 0.85 - 0.05  # the moving pad: descending
    above = growing.model_copy(update={"descend_radius_speed_above_mps": 0.3})  # counts only speed over 0.3 m/s
    assert guidance_target(drone, pad, vel, above)[1, 2] == pytest.approx(0.85)
    faster = vel * 2  # 0.6 m/s: 0.25 + 0.45 * 0.3 = 0.385 m
    assert guidance_target(drone, pad, faster, above)[1, 2] < 0.85 - 0.05
    default = GuidanceConfig()
    assert default.descend_radius_speed_s == 0.0 and default.descend_radius_speed_above_mps == 0.0  # old files


def test_descend_lookahead_measures_the_radius_from_the_pad_not_the_aim_point():
    # a drone trailing its aim point as a PID trails a ramp: right over a pad running at 0.46 m/s,
    # 0.23 m behind the aim point 0.5 s ahead
    aim = GuidanceConfig(lookahead_s=0.5, descend_radius_m=0.1)
    drone, pad, vel = np.array([[0.0, 0.0, 0.85]]), np.array([[0.0, 0.0, 0.5]]), np.array([[0.46, 0.0, 0.0]])
    assert guidance_target(drone, pad, vel, aim)[0, 2] == pytest.approx(0.85)  # outside 0.1 m of the aim point
    over = aim.model_copy(update={"descend_lookahead_s": 0.1})  # the pad 0.1 s ahead: 4.6 cm away
    t = guidance_target(drone, pad, vel, over)
    assert t[0, 2] < 0.85 - 0.05 and t[0, 0] == pytest.approx(guidance_target(drone, pad, vel, aim)[0, 0])  # same aim
    # unset is the aim point, as every file before the field; the baseline's section has it too
    assert GuidanceConfig().descend_lookahead_s is None
    same = aim.model_copy(update={"descend_lookahead_s": 0.5})
    np.testing.assert_array_equal(guidance_target(drone, pad, vel, same), guidance_target(drone, pad, vel, aim))
    tuned = Profile.model_validate({"env": {"controller": "crazyflie-pid"},
                                    "baseline": {"crazyflie_pid": {"descend_lookahead_s": 0.1}}})  # fmt: skip
    assert tuned.baseline.descend_lookahead_s == 0.1
    assert with_controller(tuned, "dsl").baseline.descend_lookahead_s is None  # the section's own there
    with pytest.raises(ValueError, match="greater than or equal to 0"):
        GuidanceConfig(descend_lookahead_s=-0.1)


def test_residual_target_is_the_guidance_target_plus_the_scaled_action():
    prof = load_profile(resolve_scenarios("lmpl")[0])
    world = World(prof.env, n=5)
    world.reset(seeds=np.arange(5, dtype=np.uint64))
    for _ in range(20):
        world.step(world.pos.copy())
    m = measure(world, prof.env.realism)
    g = GuidanceConfig()
    pad_vel = m.raw_obs[:, 12:15] + m.raw_obs[:, 3:6]
    base = guidance_target(m.drone_pos, m.pad_pos, pad_vel, g)
    action = np.linspace(-2, 2, 15).reshape(5, 3)
    got = action_target(m.drone_pos, action, 0.15, "residual", m.raw_obs, g)
    np.testing.assert_allclose(got, base + 0.15 * np.clip(action, -1, 1), atol=1e-12)
    # one drone, as a flight passes it: (3,) in, (3,) out, the same numbers
    np.testing.assert_allclose(action_target(m.drone_pos[2], action[2], 0.15, "residual", m.raw_obs[2], g), got[2])
    with pytest.raises(ValueError, match="raw observation"):
        action_target(m.drone_pos, action, 0.15, "residual")


def test_the_horizontal_gain_scales_x_and_y_at_every_pad_speed_and_the_file_carries_it(tmp_path):
    g = GuidanceConfig(residual_xy_gain=0.5)
    drone = np.zeros((3, 3))
    drone[:, 2] = 0.3
    raw = np.zeros((3, 15))
    raw[:, 9:12] = -drone  # the pad at the origin, relative to the still drone
    raw[:, 12] = [0.0, 0.1, 0.4]  # pad x velocity [m/s]: still, slow, moving
    base = guidance_target(drone, np.zeros((3, 3)), raw[:, 12:15].copy(), g)
    residual = action_target(drone, -np.ones((3, 3)), 0.1, "residual", raw, g) - base
    np.testing.assert_allclose(residual[:, :2], -0.05, atol=1e-12)
    np.testing.assert_allclose(residual[:, 2], -0.1, atol=1e-12)  # z keeps all of action_scale_m
    with pytest.raises(ValueError, match="residual_xy_gain"):
        GuidanceConfig(residual_xy_gain=1.5)
    prof = residual_profile(residual_xy_gain=0.5)
    zero_actor(prof).save(tmp_path / "a.safetensors")
    assert Agent.load(tmp_path / "a.safetensors").guidance.residual_xy_gain == 0.5


def test_files_that_state_the_removed_still_pad_gate_off_still_read():
    # every profile, run folder and actor file written while the law had the gate records its fields
    off = {"residual_xy_still_mps": 0.0, "residual_xy_full_mps": 0.0, "residual_z_still_gain": 1.0}
    assert GuidanceConfig.model_validate(off | {"lookahead_s": 0.5}) == GuidanceConfig(lookahead_s=0.5)
    with pytest.raises(ValueError, match="residual_z_still_gain is no longer part of the law"):
        GuidanceConfig.model_validate(off | {"residual_z_still_gain": 0.5})


def test_the_law_lets_a_swinging_drone_settle_over_a_still_pad_before_it_descends(tmp_path):
    g = GuidanceConfig(descend_radius_m=0.2, final_height_m=0.08, settle_speed_mps=0.1, settle_still_below_mps=0.05)
    # five drones 1 cm off their pad's centre: 0.3 m up and swinging at 0.2 m/s over a still pad; 0.3 m up and
    # slow (0.05 m/s); 0.3 m up over a pad moving at 0.3 m/s, 0.2 m/s faster than it; 5 cm up (the final
    # push) and swinging; 0.3 m up, swinging, over a pad whose estimate drifts at 0.04 m/s (still)
    drone = np.array([[0.01, 0, 0.3], [0.01, 0, 0.3], [0.01, 0, 0.3], [0.01, 0, 0.05], [0.01, 0, 0.3]])
    pad_pos, pad_vel = np.zeros((5, 3)), np.zeros((5, 3))
    pad_vel[2, 0], pad_vel[4, 1] = 0.3, 0.04
    drone_vel = pad_vel + np.array([[0.2, 0, 0], [0.05, 0, 0], [0.2, 0, 0], [0.2, 0, 0], [0, 0.2, 0]])
    law = guidance_target(drone, pad_pos, pad_vel, g)
    assert (law[:, 2] < drone[:, 2]).all()  # the law alone descends (or pushes) everywhere
    held = settle_hold(law, drone, drone_vel, pad_pos, pad_vel, g)
    np.testing.assert_array_equal(held[:, 2] == drone[:, 2], [True, False, False, False, True])
    np.testing.assert_array_equal(held[:, :2], law[:, :2])  # only the height is held
    np.testing.assert_array_equal(held[[1, 2, 3]], law[[1, 2, 3]])
    climb = law.copy()
    climb[:, 2] = 0.5
    np.testing.assert_array_equal(settle_hold(climb, drone, drone_vel, pad_pos, pad_vel, g), climb)  # never lowered
    high = drone.copy()
    high[:, 2] = 1.2  # far above the approach height (0.35 m): held there too, so it crosses high, then descends
    assert settle_hold(guidance_target(high, pad_pos, pad_vel, g), high, drone_vel, pad_pos, pad_vel, g)[0, 2] == 1.2
    off = g.model_copy(update={"settle_speed_mps": None})
    np.testing.assert_array_equal(settle_hold(law, drone, drone_vel, pad_pos, pad_vel, off), law)
    # the agent's targets go through it last: a full downward residual does not move a swinging drone down
    raw = np.zeros((5, 15))
    raw[:, 3:6], raw[:, 9:12], raw[:, 12:15] = drone_vel, pad_pos - drone, pad_vel - drone_vel
    down = action_target(drone, -np.ones((5, 3)), 0.1, "residual", raw, g)
    assert down[0, 2] == drone[0, 2] and down[1, 2] < drone[1, 2] - 0.1
    with pytest.raises(ValueError, match="settle_speed_mps"):
        GuidanceConfig(settle_speed_mps=0.0)
    prof = residual_profile(settle_speed_mps=0.1, settle_still_below_mps=0.08)
    zero_actor(prof).save(tmp_path / "a.safetensors")
    loaded = Agent.load(tmp_path / "a.safetensors").guidance
    assert (loaded.settle_speed_mps, loaded.settle_still_below_mps) == (0.1, 0.08)


def test_the_baseline_flies_the_same_guidance_law():
    prof = load_profile(resolve_scenarios("cmpl")[0])
    world = World(prof.env, n=3)
    world.reset(seeds=np.arange(3, dtype=np.uint64))
    m = measure(world, prof.env.realism)
    base = EkfPidBaseline(3, 1 / 30, prof.baseline)
    base.reset(np.ones(3, bool), m)
    got = base.targets(m)
    est = base.pad_estimate
    law = guidance_target(m.drone_pos, est[:, :3], est[:, 3:], prof.baseline)
    held = settle_hold(law, m.drone_pos, m.drone_vel, est[:, :3], est[:, 3:], prof.baseline)
    np.testing.assert_array_equal(got, held)


def test_the_feedback_term_leans_against_the_offset_and_relative_velocity_clipped_per_axis():
    drone = np.array([[0.01, -0.02, 0.5], [0.2, 0.0, 0.5], [0.0, 0.0, 0.5]])
    vel = np.array([[0.0, 0.0, -0.3], [0.0, 0.0, 0.0], [0.1, 0.0, 0.0]])
    pad, pad_vel = np.zeros((3, 3)), np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.1, -0.04, 0.0]])
    assert not feedback_step(drone, vel, pad, pad_vel, GuidanceConfig()).any()  # off by default
    got = feedback_step(drone, vel, pad, pad_vel, GuidanceConfig(feedback_gain=1.0, feedback_damping_s=0.5))
    np.testing.assert_allclose(got, [[-0.01, 0.02, 0.0],  # back towards the pad; z untouched
                                     [-0.025, 0.0, 0.0],  # clipped at feedback_max_m
                                     [0.0, -0.02, 0.0]],  # velocity relative to the pad, not to the world
                               atol=1e-12)  # fmt: skip
    vel[1, 0] = np.nan  # a lost velocity sample: no feedback on that axis, never a non-finite target
    got = feedback_step(drone, vel, pad, pad_vel, GuidanceConfig(feedback_gain=1.0, feedback_damping_s=0.5))
    assert np.isfinite(got).all() and got[1, 0] == 0.0


def test_the_baseline_and_the_agents_law_add_the_same_feedback_term():
    prof = load_profile(resolve_scenarios("cmpl")[0])
    world = World(prof.env, n=3)
    world.reset(seeds=np.arange(3, dtype=np.uint64))
    for _ in range(30):
        world.step(world.pos + np.array([0.05, -0.05, 0.1]))  # drift, so the drone moves
    m = measure(world, prof.env.realism)
    fb = {"feedback_gain": 1.0, "feedback_damping_s": 0.5}
    plain, fed = (EkfPidBaseline(3, 1 / 30, prof.baseline.model_copy(update=u)) for u in ({}, fb))
    for base in (plain, fed):
        base.reset(np.ones(3, bool), m)
    est = plain.pad_estimate
    step = feedback_step(m.drone_pos, m.drone_vel, est[:, :3], est[:, 3:], fed.cfg)
    assert np.abs(step[:, :2]).max() > 1e-3
    np.testing.assert_allclose(fed.targets(m), plain.targets(m) + step, atol=1e-12)
    g = GuidanceConfig()
    pad_vel = m.raw_obs[:, 12:15] + m.raw_obs[:, 3:6]
    law = action_target(m.drone_pos, np.zeros((3, 3)), 0.1, "residual", m.raw_obs, g)
    law_fed = action_target(m.drone_pos, np.zeros((3, 3)), 0.1, "residual", m.raw_obs, g.model_copy(update=fb))
    np.testing.assert_allclose(law_fed - law, feedback_step(m.drone_pos, m.raw_obs[:, 3:6], m.pad_pos, pad_vel,
                                                            g.model_copy(update=fb)), atol=1e-12)  # fmt: skip


def test_the_baseline_pushes_deeper_leads_fast_pads_and_settles_on_crazyflie_pid_only():
    tunings = set()
    for scenario in [*resolve_scenarios("table"), *resolve_scenarios("unseen")]:
        prof = load_profile(scenario)
        assert prof.env.controller == "crazyflie-pid"
        tunings.add(tuple(sorted(prof.baseline.crazyflie_pid.model_dump(exclude_none=True).items())))
        # make tune-baseline's deep push, step cap growing with the pad's speed and settle over a still pad
        assert (prof.baseline.final_push_m, prof.baseline.max_step_m, prof.baseline.max_step_speed_s) == (0.3, 0.3, 1.0)
        assert prof.baseline.settle_speed_mps == 0.1
        dsl = with_controller(prof, "dsl").baseline  # dsl keeps the section's own
        assert (dsl.final_push_m, dsl.max_step_m, dsl.max_step_speed_s, dsl.settle_speed_mps) == (0.05, 0.3, 0.0, None)
    assert len(tunings) == 1  # one tuning, in every scenario


def test_a_zero_residual_agent_lands_like_the_guidance_law_and_records_its_mode(tmp_path):
    prof = residual_profile(lookahead_s=0.25)
    path = tmp_path / "zero.safetensors"
    zero_actor(prof).save(path)
    agent = Agent.load(path)
    assert agent.action_mode == "residual" and agent.guidance.lookahead_s == 0.25
    scen = load_profile(resolve_scenarios("spl")[0])
    ideal = parse_profile({"env": {"realism": "ideal"}}).env.realism  # the law's own precision, without turbulence
    scen = scen.model_copy(update={"env": scen.env.model_copy(update={"realism": ideal})})
    result = run_scenario(agent.fit(scen), lambda n, dt: agent, episodes=4, seed=3, out_dir=tmp_path / "run")
    assert result.summary["success_rate"] == 1.0
    assert result.summary["precision_cm"]["mean"] < 2.0  # the law centres on a static pad
    flown = load_profile(tmp_path / "run" / "profile.yaml").env
    assert flown.action_mode == "residual" and flown.guidance.lookahead_s == 0.25
    run = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert run["controller_config"]["action_mode"] == "residual"
    # the flight maps the action the same way, one drone at a time
    world = World(agent.fit(scen).env, n=1)
    world.reset(seeds=np.array([7], dtype=np.uint64))
    m = measure(world, scen.env.realism)
    np.testing.assert_array_equal(FlightPilot(agent).target(m.drone_pos[0], m.raw_obs[0]), agent.targets(m)[0])


def test_an_old_actor_file_acts_in_offset_mode(tmp_path):
    meta = training_meta(Profile())
    for key in ("action_mode", "guidance"):
        meta.pop(key)
    path = tmp_path / "old.safetensors"
    MlpActor([(np.ones((8, 15)), np.zeros(8)), (np.ones((3, 8)), np.zeros(3))], meta).save(path)
    assert Agent.load(path).action_mode == "offset"


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"action_mode": "teleport"}, "action_mode"),
        ({"guidance": "{not json"}, "guidance is not JSON"),
        ({"guidance": json.dumps({"lookahead_s": -1})}, "guidance"),
        ({"guidance": json.dumps({"residual_xy_turn_still_mps": 0.3})}, "residual_xy_turn_full_mps .* at least"),
        # the still-pad gate, on: the law no longer has it, so the file is refused, not flown without it
        ({"guidance": json.dumps({"residual_xy_still_mps": 0.1})}, "residual_xy_still_mps is no longer part of"),
        ({"guidance": json.dumps({"residual_xy_kick": 0.1})}, r"guidance\.residual_xy_kick: Extra inputs"),
    ],
)
def test_a_bad_action_contract_is_refused_in_one_line(tmp_path, change, match):
    meta = training_meta(residual_profile()) | change
    path = tmp_path / "bad.safetensors"
    MlpActor([(np.ones((8, 15)), np.zeros(8)), (np.ones((3, 8)), np.zeros(3))], meta).save(path)
    with pytest.raises(PolicyError, match=match) as exc:
        Agent.load(path)
    assert str(path) in str(exc.value) and "\n" not in str(exc.value)


def test_residual_actor_without_guidance_is_refused(tmp_path):
    meta = training_meta(residual_profile())
    meta.pop("guidance")
    path = tmp_path / "bad.safetensors"
    MlpActor([(np.ones((8, 15)), np.zeros(8)), (np.ones((3, 8)), np.zeros(3))], meta).save(path)
    with pytest.raises(PolicyError, match="lacks guidance"):
        Agent.load(path)


def test_linear_away_prob_mixes_chases_into_linear_episodes():
    n = 400
    cfg = PadConfig(motions=["linear"], linear_away_s=3.0, linear_away_prob=0.5)
    pad = PadState(n)
    reset_pad(pad, np.arange(n), np.arange(n, dtype=np.uint64) + 11, cfg)
    runs = pad.away_s == 3.0
    assert np.all(pad.motion == LINEAR) and set(np.unique(pad.away_s)) == {0.0, 3.0}
    assert 0.4 < runs.mean() < 0.6
    assert np.all(pad.next_change_s[runs] >= 3.0)
    # every linear pad runs away with the default share 1 (the chase scenarios)
    full = PadState(n)
    reset_pad(full, np.arange(n), np.arange(n, dtype=np.uint64) + 11, cfg.model_copy(update={"linear_away_prob": 1.0}))
    assert np.all(full.away_s == 3.0)


def test_centring_costs_offset_close_above_the_pad():
    env = EnvConfig(reward=RewardConfig(centring_k=2.0, centring_height_m=0.3))
    world = World(env, n=2)
    world.reset(seeds=np.arange(2, dtype=np.uint64))
    world.pos[:] = world.pad.pos + np.array([[0.0, 0.0, 0.2], [0.1, 0.0, 0.2]])  # 20 cm above, 0 / 10 cm off
    world.vel[:] = world.pad.vel
    d = np.linalg.norm(world.pad.pos - world.pos, axis=1)
    r = landing_reward(world, d, env.reward)
    plain = landing_reward(world, d, env.reward.model_copy(update={"centring_k": 0.0}))
    assert r[0] == pytest.approx(plain[0])
    assert r[1] < plain[1] - 0.05  # 2.0/m * 0.1 m inside the tanh


def test_precision_scale_sets_where_the_success_bonus_bottoms_out():
    from tornadodrone.env.world import Status

    world = World(EnvConfig(), n=3)
    world.reset(seeds=np.arange(3, dtype=np.uint64))
    world.status[:] = Status.SUCCESS
    world.td_offset[:] = [0.0, 0.05, 0.2]
    d = np.zeros(3)
    sharp = landing_reward(world, d, RewardConfig(success_bonus=50, precision_weight=1.0, precision_scale_m=0.1))
    np.testing.assert_allclose(sharp, [50.0, 25.0, 0.0])
    half_pad = landing_reward(world, d, RewardConfig(success_bonus=50, precision_weight=1.0))
    np.testing.assert_allclose(half_pad, [50.0, 40.0, 10.0])  # over half the 0.5 m pad side


def test_exp_precision_shape_is_steepest_at_the_centre_and_never_flat():
    from tornadodrone.env.world import Status

    world = World(EnvConfig(), n=4)
    world.reset(seeds=np.arange(4, dtype=np.uint64))
    world.status[:] = Status.SUCCESS
    world.td_offset[:] = [0.0, 0.01, 0.02, 0.2]
    cfg = RewardConfig(success_bonus=50, precision_weight=1.0, precision_scale_m=0.02, precision_shape="exp")
    r = landing_reward(world, np.zeros(4), cfg)
    np.testing.assert_allclose(r, 50 * np.exp(-np.array([0.0, 0.5, 1.0, 10.0])), rtol=1e-6)
    assert r[0] - r[1] > r[1] - r[2] > 0  # the first centimetre costs the most
    assert r[3] > 0  # far landings still beat the linear shape's flat zero


def test_action_cost_charges_the_squared_clipped_action():
    env = EnvConfig(reward=RewardConfig(action_k=0.1))
    world = World(env, n=3)
    world.reset(seeds=np.arange(3, dtype=np.uint64))
    world.pos[:] = world.pad.pos + np.array([0.0, 0.0, 0.5])
    world.vel[:] = world.pad.vel
    d = np.linalg.norm(world.pad.pos - world.pos, axis=1)
    action = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [5.0, -5.0, 0.0]])  # the last clips to (1, -1, 0)
    r = landing_reward(world, d, env.reward, action)
    free = landing_reward(world, d, env.reward)  # no action given: no cost
    assert r[0] == pytest.approx(free[0])
    shaped = np.arctanh(free.astype(np.float64))
    np.testing.assert_allclose(np.arctanh(r[1:].astype(np.float64)), shaped[1:] - 0.1 * np.array([1.0, 2.0]),
                               atol=1e-5)  # fmt: skip


def test_a_speed_scaled_time_penalty_spares_a_still_pad_and_is_full_on_a_fast_one():
    env = EnvConfig(reward=RewardConfig(time_penalty=0.2, time_penalty_full_mps=0.2))
    world = World(env, n=3)
    world.reset(seeds=np.arange(3, dtype=np.uint64))
    world.pad.vel[:] = [[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.0, 0.4, 0.0]]  # still, half, past full
    world.pos[:] = world.pad.pos + np.array([0.0, 0.0, 0.5])
    world.vel[:] = world.pad.vel
    d = np.linalg.norm(world.pad.pos - world.pos, axis=1)
    scaled = np.arctanh(landing_reward(world, d, env.reward).astype(np.float64))
    free = np.arctanh(landing_reward(world, d, env.reward.model_copy(update={"time_penalty": 0.0})).astype(np.float64))
    np.testing.assert_allclose(free - scaled, [0.0, 0.1, 0.2], atol=1e-5)


def _raw_with_pad_velocity(pad_vel_xy: np.ndarray) -> np.ndarray:
    """Raw observations (n, 15) of still drones 0.3 m over a pad at the origin moving at ``pad_vel_xy`` (n, 2)."""
    raw = np.zeros((len(pad_vel_xy), 15))
    raw[:, 9:12] = [0.0, 0.0, -0.3]
    raw[:, 12:14] = pad_vel_xy
    return raw


def test_the_turn_memory_reports_the_pads_velocity_change_within_its_window_and_forgets_on_reset():
    memory = PadTurnMemory(window_steps=3)
    straight, turned = np.array([[0.3, 0.0], [0.3, 0.0]]), np.array([[-0.3, 0.0], [0.3, 0.0]])
    np.testing.assert_allclose(memory.update(_raw_with_pad_velocity(straight)), [0.0, 0.0])  # starts still
    np.testing.assert_allclose(memory.update(_raw_with_pad_velocity(straight)), [0.0, 0.0])
    np.testing.assert_allclose(memory.update(_raw_with_pad_velocity(turned)), [0.6, 0.0])  # pad 0 turned back
    for _ in range(2):  # the turn counts for three steps in all: the window, while a straight step is in it
        np.testing.assert_allclose(memory.update(_raw_with_pad_velocity(turned)), [0.6, 0.0])
    np.testing.assert_allclose(memory.update(_raw_with_pad_velocity(turned)), [0.0, 0.0])  # then forgotten
    memory.update(_raw_with_pad_velocity(straight))  # pad 0 turns again
    memory.reset(np.array([True, False]), _raw_with_pad_velocity(np.array([[0.0, 0.2], [0.0, 0.2]])))
    # pad 0's past is now its reset; pad 1 keeps its own
    np.testing.assert_allclose(memory.update(_raw_with_pad_velocity(np.array([[0.0, 0.2], [-0.3, 0.0]]))),
                               [0.0, 0.6])  # fmt: skip
    np.testing.assert_allclose(PadTurnMemory(2).update(_raw_with_pad_velocity(np.ones((5, 2)))), np.zeros(5))
    lost = PadTurnMemory(2)  # a lost sample neither turns the pad nor poisons the window after it
    lost.update(_raw_with_pad_velocity(straight))
    assert np.array_equal(lost.update(_raw_with_pad_velocity(np.full((2, 2), np.nan))), [0.0, 0.0])
    np.testing.assert_allclose(lost.update(_raw_with_pad_velocity(turned)), [0.6, 0.0])
    assert PadTurnMemory.for_law(GuidanceConfig(), 30) is None
    assert PadTurnMemory.for_law(GuidanceConfig(residual_xy_turn_window_s=1.0), 30).window_steps == 30


def test_the_turn_gate_keeps_the_horizontal_residual_off_on_a_straight_run_and_the_file_carries_it(tmp_path):
    g = GuidanceConfig(residual_xy_turn_window_s=1.0, residual_xy_turn_still_mps=0.1, residual_xy_turn_full_mps=0.2)
    raw = _raw_with_pad_velocity(np.tile([0.3, 0.0], (4, 1)))
    drone = np.tile([0.0, 0.0, 0.3], (4, 1))
    base = guidance_target(drone, np.zeros((4, 3)), raw[:, 12:15].copy(), g)
    turn = np.array([0.0, 0.1, 0.15, 0.5])  # [m/s] each pad's velocity change within the window
    residual = action_target(drone, np.ones((4, 3)), 0.1, "residual", raw, g, turn) - base
    np.testing.assert_allclose(residual[:, 0], [0.0, 0.0, 0.05, 0.1], atol=1e-12)
    np.testing.assert_allclose(residual[:, 1], residual[:, 0], atol=1e-12)
    np.testing.assert_allclose(residual[:, 2], 0.1, atol=1e-12)  # the height residual is not gated
    np.testing.assert_allclose(residual_xy_turn_fraction(turn, GuidanceConfig()), 1.0)  # off: all of it
    with pytest.raises(ValueError, match="turn gate needs"):
        action_target(drone, np.ones((4, 3)), 0.1, "residual", raw, g)
    with pytest.raises(ValueError, match="residual_xy_turn_full_mps .* at least"):
        GuidanceConfig(residual_xy_turn_still_mps=0.3, residual_xy_turn_full_mps=0.2)
    prof = residual_profile(residual_xy_turn_window_s=1.0)
    zero_actor(prof).save(tmp_path / "a.safetensors")
    assert Agent.load(tmp_path / "a.safetensors").guidance.residual_xy_turn_window_s == 1.0


def test_the_agent_and_the_training_env_keep_the_turn_gates_memory(monkeypatch):
    prof = residual_profile(residual_xy_turn_window_s=0.1, residual_xy_turn_still_mps=0.1,
                            residual_xy_turn_full_mps=0.2)  # fmt: skip
    rng = np.random.default_rng(0)
    half = [(rng.normal(size=(8, 15)), rng.normal(size=8)), (np.zeros((3, 8)), np.full(3, np.arctanh(0.5)))]
    agent = Agent.from_actor(MlpActor(half, training_meta(prof)))  # every action (0.5, 0.5, 0.5)
    g = agent.guidance

    def step(pad_vel_xy):
        raw = _raw_with_pad_velocity(np.array(pad_vel_xy, float))
        drone = np.tile([0.0, 0.0, 0.3], (len(raw), 1))
        m = Measurement(raw, drone, np.zeros_like(drone), np.zeros_like(drone), np.zeros(len(raw)))
        return m, agent.targets(m) - guidance_target(drone, np.zeros_like(drone), raw[:, 12:15].copy(), g)

    m, residual = step([[0.3, 0.0], [0.3, 0.0]])
    np.testing.assert_allclose(residual[:, :2], 0.0, atol=1e-12)  # a straight run: the law alone in x and y
    _, residual = step([[-0.3, 0.0], [0.3, 0.0]])  # pad 0 turns back
    np.testing.assert_allclose(residual[:, 0], [0.075, 0.0], atol=1e-6)
    agent.reset(np.array([True, False]), m)  # a new episode forgets pad 0's turn
    _, residual = step([[0.3, 0.0], [0.3, 0.0]])
    np.testing.assert_allclose(residual[:, 0], 0.0, atol=1e-6)

    # the training env passes its own memory's change of the observation it acted on
    env_cfg = prof.env.model_copy(update={"realism": prof.env.realism.model_copy(update={"mocap_noise_m": 0.0})})
    env = TornadoVecEnv(env_cfg, n_envs=3, seed=0)
    seen: list = []
    monkeypatch.setattr("tornadodrone.env.vec_env.env_action_target",
                        lambda pos, act, raw, cfg, turn: seen.append((raw.copy(), turn)) or pos)  # fmt: skip
    env.reset()
    mirror = PadTurnMemory.for_law(env_cfg.guidance, env_cfg.policy_hz)
    for _ in range(4):
        env.step(np.zeros((3, 3), np.float32))
    for raw, turn in seen:
        np.testing.assert_allclose(turn, mirror.update(raw))
